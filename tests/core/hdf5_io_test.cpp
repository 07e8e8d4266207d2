// The core's HDF5 helpers: writer, appender and reader round trips, provenance,
// attributes of every kind, and errors that name the file and dataset.
#include "shakelab/core/hdf5_io.hpp"

#include <gtest/gtest.h>

#include "shakelab/core/error.hpp"
#include "shakelab/core/hdf5_api.hpp"
#include "test_support.hpp"

namespace shakelab::core {
namespace {

TEST(Hdf5Io, WriterAppenderReaderRoundTrip) {
  const auto dir = test::scratch_dir();
  const std::string path = (dir / "a.h5").string();
  {
    H5Writer w(path);
    w.write_provenance({"cmd --x 'a b'", "movie.mkv", 1000.0});
    w.write("/g/h/values", std::vector<double>{1.5, -2.0}, {{"units", std::string("m")}});
    const std::vector<std::uint16_t> img{1, 2, 3, 4, 5, 6};
    w.write("/img", img.data(), {2, 3}, {{"axes", std::string("row, column")}});
    H5Appender<float> app(w, "/rows", {3}, {{"units", std::string("1")}}, 2);
    const float r0[3] = {1, 2, 3}, r1[3] = {4, 5, 6}, r2[3] = {7, 8, 9};
    app.append(r0);
    app.append(r1);
    app.append(r2);  // crosses a chunk boundary (2 records per chunk)
    EXPECT_EQ(app.size(), 3u);
    w.write_string("/note", "line one\nline two");
    w.set_attrs("/g", {{"n", std::int64_t{7}}, {"list", std::vector<double>{1, 2}}, {"s", std::string("x")}});
    w.close();
  }
  H5Reader r(path);
  EXPECT_EQ(r.read<double>("/g/h/values"), (std::vector<double>{1.5, -2.0}));
  std::vector<hsize_t> dims;
  EXPECT_EQ(r.read<std::uint16_t>("/img", &dims), (std::vector<std::uint16_t>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(dims, (std::vector<hsize_t>{2, 3}));
  EXPECT_EQ(r.dims("/rows"), (std::vector<hsize_t>{3, 3}));
  EXPECT_EQ(r.read<float>("/rows")[8], 9.0f);
  EXPECT_EQ(r.read_string("/note"), "line one\nline two");
  EXPECT_EQ(r.attr_int("/g", "n"), 7);
  EXPECT_EQ(r.attr_doubles("/g", "list"), (std::vector<double>{1, 2}));
  EXPECT_EQ(r.attr_string("/g/h/values", "units"), "m");
  EXPECT_EQ(r.attr_string("/", "command_line"), "cmd --x 'a b'");
  EXPECT_EQ(r.attr_double("/", "source_fps"), 1000.0);
  EXPECT_TRUE(r.has_attr("/", "created_utc"));
  EXPECT_FALSE(r.exists("/g/missing"));
  EXPECT_FALSE(r.exists("/nothing/deeper"));  // a missing parent is no error
}

// Crash safety: a compressed chunk rewritten as it filled changed size and moved, and
// libhdf5 could hand its old bytes to another dataset in the same flush while the index
// on disk still pointed there (a kill -9 in that flush left a chunk that does not
// inflate). So the appender holds a partial chunk in memory: a flush writes no partial
// chunk, each chunk reaches the file once, and close() writes the last partial one.
TEST(Hdf5Io, AppenderWritesEachCompressedChunkOnceAndClosesWithTheRest) {
  const auto dir = test::scratch_dir();
  const std::string path = (dir / "c.h5").string();
  const auto storage = [](H5Writer& w, const char* name) {
    const Hdf5Api& h = hdf5_api();
    H5Id ds(h.H5Dopen2(w.file(), name, H5P_DEFAULT));
    return h.H5Dget_storage_size(ds.get());
  };
  {
    H5Writer w(path);
    H5Appender<float> app(w, "/rows", {64}, {}, 16);
    std::vector<float> rec(64);
    for (int k = 0; k < 15; ++k) {
      for (int i = 0; i < 64; ++i) rec[static_cast<std::size_t>(i)] = static_cast<float>(k * 64 + i);
      app.append(rec.data());
    }
    w.flush();
    EXPECT_EQ(storage(w, "/rows"), 0u) << "a partial chunk reached the file";
    for (int k = 15; k < 20; ++k) {
      for (int i = 0; i < 64; ++i) rec[static_cast<std::size_t>(i)] = static_cast<float>(k * 64 + i);
      app.append(rec.data());
    }
    w.flush();
    const auto one_chunk = storage(w, "/rows");
    EXPECT_GT(one_chunk, 0u) << "the whole first chunk was not written";
    EXPECT_EQ(app.size(), 20u);
    app.close();
    EXPECT_GT(storage(w, "/rows"), one_chunk);
    EXPECT_THROW(app.append(rec.data()), Error);
    w.close();
  }
  H5Reader r(path);
  EXPECT_EQ(r.dims("/rows"), (std::vector<hsize_t>{20, 64}));
  const auto v = r.read<float>("/rows");
  for (std::size_t i = 0; i < v.size(); ++i) ASSERT_EQ(v[i], static_cast<float>(i)) << i;
}

TEST(Hdf5Io, ErrorsNameFileAndDataset) {
  const auto dir = test::scratch_dir();
  const std::string path = (dir / "b.h5").string();
  {
    H5Writer w(path);
    w.write("/x", std::vector<float>{1});
    w.close();
  }
  H5Reader r(path);
  try {
    r.read<float>("/y");
    FAIL() << "read a missing dataset";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("/y"), std::string::npos) << m;
    EXPECT_NE(m.find("b.h5"), std::string::npos) << m;
  }
  EXPECT_THROW(H5Reader((dir / "none.h5").string()), Error);
  EXPECT_THROW(H5Writer((dir / "no_dir" / "c.h5").string()), Error);
}

TEST(Hdf5Io, CommandLineIsShellQuoted) {
  const char* argv[] = {"shakelab", "piv", "a b.mkv", "it's"};
  EXPECT_EQ(join_command_line(4, argv), "shakelab piv 'a b.mkv' 'it'\\''s'");
}

}  // namespace
}  // namespace shakelab::core
