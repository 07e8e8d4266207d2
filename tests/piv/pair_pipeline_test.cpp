// Tests of libpiv/src/pair_pipeline.cpp: several pairs analysed at once, one thread
// each, give the same fields as one thread, in submission order, with a bounded
// number of pairs in flight, and errors of the analysis or of the sink come back to
// the submitting thread.
#include "shakelab/piv/pair_pipeline.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>

#include "shakelab/piv/synthetic_flow.hpp"
#include "shakelab/core/error.hpp"
#include "test_support.hpp"

namespace sp = shakelab::piv;

namespace {

struct Pair {
  sp::FloatImage a, b;
};

// Pairs under different uniform shifts (with a static mask on some), so that a
// result handed on under the wrong sequence number would not match.
std::vector<Pair> make_pairs(int count, int size) {
  const auto seed = shakelab::test::test_seed(41);
  std::vector<Pair> pairs;
  for (int k = 0; k < count; ++k) {
    sp::FlowOptions flow;
    flow.kind = sp::FlowKind::kUniform;
    flow.u_px = 0.7 * k - 2.0;
    flow.v_px = 1.3 - 0.4 * k;
    sp::ParticleOptions po;
    po.width_px = po.height_px = size;
    po.seed = seed + static_cast<std::uint64_t>(k);
    const auto r = sp::render_pair(flow, po);
    Pair p;
    sp::to_float(r.a.view(), r.bit_depth, p.a);
    sp::to_float(r.b.view(), r.bit_depth, p.b);
    pairs.push_back(std::move(p));
  }
  return pairs;
}

sp::MaskImage left_mask(int size) {
  sp::MaskImage m(size, size, 0);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size / 4; ++x) m(x, y) = 255;
  return m;
}

// Bit-for-bit equality: the pipeline runs the same arithmetic per window as one
// thread does, so nothing may differ (no tolerance).
void expect_same(const sp::VectorField& want, const sp::VectorField& got, std::int64_t k) {
  ASSERT_EQ(want.size(), got.size()) << "pair " << k;
  for (std::size_t i = 0; i < want.size(); ++i) {
    ASSERT_EQ(want.u[i], got.u[i]) << "pair " << k << " vector " << i;
    ASSERT_EQ(want.v[i], got.v[i]) << "pair " << k << " vector " << i;
    ASSERT_EQ(want.flag[i], got.flag[i]) << "pair " << k << " vector " << i;
    ASSERT_EQ(want.correlation[i], got.correlation[i]) << "pair " << k << " vector " << i;
  }
}

}  // namespace

TEST(PairPipeline, SameFieldsAsOneThreadInSubmissionOrder) {
  const int size = 128, count = 7;  // odd: the last pair runs alone
  const auto pairs = make_pairs(count, size);
  const auto mask = left_mask(size);
  sp::PivOptions o;
  o.windows_px = {32, 16};
  o.threads = 1;
  const sp::PivAnalyzer one(o);
  std::vector<sp::VectorField> want;
  std::vector<int> want_passes;
  for (int k = 0; k < count; ++k) {
    sp::PivSummary s;
    want.push_back(one.analyze(pairs[k].a, pairs[k].b, k % 2 ? &mask : nullptr, &s));
    want_passes.push_back(s.passes_run);
  }
  // The analyser given to the pipeline asks for 2 threads per pair: the pipeline
  // runs its one-thread copy (a field does not depend on the thread count either).
  o.threads = 2;
  const sp::PivAnalyzer two(o);
  for (int workers : {1, 2, 3}) {
    std::int64_t seen = 0;
    {
      sp::PairPipeline pipe(two, workers, [&](sp::PairPipeline::Result& r) {
        ASSERT_EQ(r.sequence, seen) << workers << " workers: out of order";
        EXPECT_EQ(r.frame_a, 10 * r.sequence);
        EXPECT_EQ(r.frame_b, 10 * r.sequence + 1);
        ASSERT_NE(r.a, nullptr);
        EXPECT_EQ(r.a->data()[0], pairs[static_cast<std::size_t>(r.sequence)].a.data()[0]);
        expect_same(want[static_cast<std::size_t>(r.sequence)], r.field, r.sequence);
        EXPECT_EQ(r.summary.passes_run, want_passes[static_cast<std::size_t>(r.sequence)]);
        ++seen;
      });
      EXPECT_EQ(pipe.workers(), workers);
      EXPECT_EQ(pipe.capacity(), 2 * workers);
      // The caller's images are reused at once (as PairStream's ring is): the pipeline
      // must have copied them.
      sp::FloatImage a, b;
      for (int k = 0; k < count; ++k) {
        a = pairs[k].a;
        b = pairs[k].b;
        pipe.submit(a, b, k % 2 ? &mask : nullptr, 10 * k, 10 * k + 1);
        a.fill(0.5f);
        b.fill(0.5f);
      }
      pipe.finish();
    }
    EXPECT_EQ(seen, count) << workers << " workers";
  }
}

// A slow sink (the HDF5 writer on a busy disk) holds the producer back: never more
// than capacity() pairs between submit() and the sink, so memory does not grow
// with the movie.
TEST(PairPipeline, PairsInFlightAreBounded) {
  const int size = 64, count = 12;
  const auto pairs = make_pairs(2, size);
  sp::PivOptions o;
  o.windows_px = {32};
  const sp::PivAnalyzer piv(o);
  std::atomic<std::int64_t> returned{0};
  std::int64_t most = 0;
  {
    sp::PairPipeline pipe(piv, 2, [&](sp::PairPipeline::Result& r) {
      // Pairs submitted but not yet through the sink, this one included.
      most = std::max(most, returned.load() - r.sequence);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }, 3);
    EXPECT_EQ(pipe.capacity(), 3);
    for (int k = 0; k < count; ++k) {
      pipe.submit(pairs[k % 2].a, pairs[k % 2].b, nullptr, k, k + 1);
      ++returned;
    }
    pipe.finish();
  }
  EXPECT_LE(most, 3);
  EXPECT_GE(most, 2) << "the producer never ran ahead of the sink: the test shows nothing";
}

TEST(PairPipeline, ErrorsOfTheAnalysisAndOfTheSinkReachTheProducer) {
  const int size = 64;
  const auto pairs = make_pairs(1, size);
  sp::PivOptions o;
  o.windows_px = {32};
  const sp::PivAnalyzer piv(o);
  {  // images of different sizes: analyze() throws on a worker
    sp::PairPipeline pipe(piv, 2, [](sp::PairPipeline::Result&) {});
    sp::FloatImage small(32, 32, 0.5f);
    try {
      for (int k = 0; k < 50; ++k) pipe.submit(pairs[0].a, small, nullptr, k, k + 1);
      pipe.finish();
      FAIL() << "no error";
    } catch (const shakelab::Error& e) {
      EXPECT_NE(std::string(e.what()).find("different sizes"), std::string::npos) << e.what();
    }
  }
  {  // the sink (the file writer) fails on the second pair
    std::int64_t sunk = 0;
    sp::PairPipeline pipe(piv, 2, [&](sp::PairPipeline::Result& r) {
      if (r.sequence == 1) throw shakelab::Error("disk full");
      ++sunk;
    });
    try {
      for (int k = 0; k < 50; ++k) pipe.submit(pairs[0].a, pairs[0].b, nullptr, k, k + 1);
      pipe.finish();
      FAIL() << "no error";
    } catch (const shakelab::Error& e) {
      EXPECT_STREQ(e.what(), "disk full");
    }
    EXPECT_EQ(sunk, 1) << "pairs after the failed one were handed on";
  }
}
