#include "shakelab/core/hdf5_chunks.hpp"

#include <zlib.h>

#include <algorithm>
#include <cstdint>
#include <limits>

#include "shakelab/core/error.hpp"
#include "shakelab/core/hdf5_api.hpp"

namespace shakelab::core {

ChunkCheck::ChunkCheck(hid_t ds, std::string where) : ds_(ds), where_(std::move(where)) {
  const Hdf5Api& h = hdf5_api();
  const hid_t dcpl = h.H5Dget_create_plist(ds_);
  if (dcpl < 0) return;
  const auto close_plist = [&] { h.H5Pclose(dcpl); };
  const int nf = h.H5Pget_layout(dcpl) == H5D_CHUNKED ? h.H5Pget_nfilters(dcpl) : -1;
  if (nf == 0) {
    // Chunked without filters (found by fuzz_checkpoint: a damaged pipeline left
    // none, and HDF5 1.10.8 copied 608 bytes out of the 61 the dataset stores): every
    // allocated chunk then stores exactly the chunk's bytes, so the dataset's storage
    // must be their number times that; the per-chunk query reports the nominal size
    // for an unfiltered chunk, so only the total can tell.
    close_plist();
    refuse_short_unfiltered_storage();
    return;
  }
  if (nf < 0) {
    close_plist();
    return;
  }
  bool ok = true;
  for (int i = 0; i < nf; ++i) {
    unsigned flags = 0, filter_config = 0;
    std::size_t nelmts = 0;
    char name[64];
    const H5Z_filter_t id = h.H5Pget_filter2(dcpl, static_cast<unsigned>(i), &flags, &nelmts, nullptr, sizeof name, name,
                                           &filter_config);
    const bool last = i == nf - 1;
    if (last ? id != H5Z_FILTER_DEFLATE : id != H5Z_FILTER_SHUFFLE) ok = false;
    if (!last && id == H5Z_FILTER_SHUFFLE) shuffle_bit_ |= 1u << i;
  }
  deflate_bit_ = 1u << (nf - 1);
  const hid_t space = h.H5Dget_space(ds_);
  const int rank = space >= 0 ? h.H5Sget_simple_extent_ndims(space) : -1;
  if (ok && rank > 0) {
    dims_.resize(static_cast<std::size_t>(rank));
    chunk_.resize(static_cast<std::size_t>(rank));
    h.H5Sget_simple_extent_dims(space, dims_.data(), nullptr);
    ok = h.H5Pget_chunk(dcpl, rank, chunk_.data()) == rank;
  } else {
    ok = false;
  }
  if (space >= 0) h.H5Sclose(space);
  close_plist();
  const hid_t type = ok ? h.H5Dget_type(ds_) : -1;
  const std::size_t elem = type >= 0 ? h.H5Tget_size(type) : 0;
  if (type >= 0) h.H5Tclose(type);
  if (!ok || elem == 0) return;
  // Sizes from the file itself: refuse what cannot be a real chunk (HDF5 limits a
  // chunk to 4 GiB) rather than allocate for it.
  double bytes = static_cast<double>(elem), chunks = 1;
  for (std::size_t d = 0; d < dims_.size(); ++d) {
    if (chunk_[d] == 0) return;
    bytes *= static_cast<double>(chunk_[d]);
    chunks *= static_cast<double>((dims_[d] + chunk_[d] - 1) / chunk_[d]);
  }
  if (bytes > 4294967295.0)
    throw Error(where_ + ": chunks of " + std::to_string(bytes) + " bytes (HDF5 allows at most 4 GiB)");
  if (chunks > 1e9) return;  // too many chunks to track; left to HDF5
  chunk_bytes_ = static_cast<std::size_t>(bytes);
  const hid_t file = h.H5Iget_file_id(ds_);
  hsize_t file_bytes = 0;
  if (file < 0 || h.H5Fget_filesize(file, &file_bytes) < 0) file_bytes = std::numeric_limits<hsize_t>::max();
  if (file >= 0) h.H5Fclose(file);
  file_bytes_ = file_bytes;
  elem_bytes_ = elem;
  checked_.assign(static_cast<std::size_t>(chunks), 0);
  active_ = true;
}

void ChunkCheck::refuse_short_unfiltered_storage() const {
  const Hdf5Api& h = hdf5_api();
  const hid_t dcpl = h.H5Dget_create_plist(ds_);
  const hid_t space = h.H5Dget_space(ds_);
  const hid_t type = h.H5Dget_type(ds_);
  const int rank = space >= 0 ? h.H5Sget_simple_extent_ndims(space) : -1;
  double bytes = type >= 0 ? static_cast<double>(h.H5Tget_size(type)) : 0.0;
  hsize_t allocated = 0;
  if (rank > 0 && rank <= H5S_MAX_RANK && dcpl >= 0) {
    hsize_t chunk[H5S_MAX_RANK];
    if (h.H5Pget_chunk(dcpl, rank, chunk) == rank) {
      for (int d = 0; d < rank; ++d) bytes *= static_cast<double>(chunk[d]);
      if (h.H5Dget_num_chunks(ds_, space, &allocated) < 0) allocated = 0;
    }
  }
  if (type >= 0) h.H5Tclose(type);
  if (space >= 0) h.H5Sclose(space);
  if (dcpl >= 0) h.H5Pclose(dcpl);
  const double stored = static_cast<double>(h.H5Dget_storage_size(ds_));
  const double expected = bytes * static_cast<double>(allocated);
  if (allocated > 0 && stored < expected)
    throw Error(where_ + ": stores " + std::to_string(static_cast<long long>(stored)) + " bytes for " +
                std::to_string(allocated) + " unfiltered chunks of " + std::to_string(static_cast<long long>(bytes)) +
                " bytes: the file is damaged");
}

void ChunkCheck::check(const hsize_t* offset, const hsize_t* count) {
  if (!active_) return;
  const std::size_t rank = dims_.size();
  std::vector<hsize_t> first(rank), last(rank), idx(rank);
  for (std::size_t d = 0; d < rank; ++d) {
    if (count[d] == 0) return;
    first[d] = offset[d] / chunk_[d];
    last[d] = (offset[d] + count[d] - 1) / chunk_[d];
  }
  idx = first;
  for (;;) {
    check_chunk(idx);
    std::size_t d = rank;
    while (d > 0) {
      --d;
      if (++idx[d] <= last[d]) break;
      idx[d] = first[d];
      if (d == 0) return;
    }
  }
}

void ChunkCheck::check_all() {
  if (!active_) return;
  std::vector<hsize_t> zero(dims_.size(), 0);
  for (auto d : dims_)
    if (d == 0) return;
  check(zero.data(), dims_.data());
}

void ChunkCheck::check_chunk(const std::vector<hsize_t>& chunk_index) {
  const Hdf5Api& h = hdf5_api();
  std::size_t flat = 0;
  std::vector<hsize_t> offset(dims_.size());
  for (std::size_t d = 0; d < dims_.size(); ++d) {
    const hsize_t n = (dims_[d] + chunk_[d] - 1) / chunk_[d];
    flat = flat * static_cast<std::size_t>(n) + static_cast<std::size_t>(chunk_index[d]);
    offset[d] = chunk_index[d] * chunk_[d];
  }
  if (flat >= checked_.size() || checked_[flat]) return;
  const auto chunk_name = [&] {
    std::string s = "[";
    for (std::size_t d = 0; d < offset.size(); ++d) s += (d ? ", " : "") + std::to_string(offset[d]);
    return s + "]";
  };
  hsize_t stored = 0;
  // Not allocated (never written): HDF5 returns the fill value, nothing to inflate.
  if (h.H5Dget_chunk_storage_size(ds_, offset.data(), &stored) < 0 || stored == 0) {
    checked_[flat] = 1;
    return;
  }
  bool shuffled = false;
  load_chunk(offset, chunk_name(), &shuffled, false);
  checked_[flat] = 1;
}

const std::vector<unsigned char>& ChunkCheck::load_chunk(const std::vector<hsize_t>& offset,
                                                         const std::string& chunk_name, bool* shuffled, bool keep) {
  const Hdf5Api& h = hdf5_api();
  hsize_t stored = 0;
  if (h.H5Dget_chunk_storage_size(ds_, offset.data(), &stored) < 0 || stored == 0)
    throw Error(where_ + ": the chunk at " + chunk_name + " is not stored");
  // Bounds from physics of the file, before any allocation sized by its metadata
  // (found by fuzz_checkpoint: a damaged index asking for gigabytes): a chunk cannot
  // store more bytes than the file holds, and deflate cannot expand more than 1032:1.
  if (stored > file_bytes_ || stored > 2 * static_cast<hsize_t>(chunk_bytes_) + 1024)
    throw Error(where_ + ": the chunk at " + chunk_name + " stores " + std::to_string(stored) +
                " bytes for " + std::to_string(chunk_bytes_) + " bytes of data in a file of " +
                std::to_string(file_bytes_) + " bytes: the file is damaged");
  raw_.resize(static_cast<std::size_t>(stored));
  std::uint32_t mask = 0;
  if (h.H5Dread_chunk(ds_, H5P_DEFAULT, offset.data(), &mask, raw_.data()) < 0)
    throw Error(where_ + ": cannot read the chunk at " + chunk_name + ": the file is damaged");
  std::size_t got = raw_.size();
  const bool deflated = (mask & deflate_bit_) == 0;
  if (deflated) {
    if (static_cast<double>(chunk_bytes_) > 1032.0 * static_cast<double>(stored) + 1024.0)
      throw Error(where_ + ": the chunk at " + chunk_name + " stores " + std::to_string(stored) + " bytes, too few for " +
                  std::to_string(chunk_bytes_) + " bytes of data (deflate expands at most 1032:1): the file is damaged");
    // Inflated into a buffer of the chunk's size when the caller wants the bytes,
    // else through a small scratch buffer, counting.
    constexpr std::size_t kScratch = 1 << 16;
    const bool whole = keep;
    inflated_.resize(whole ? chunk_bytes_ + 1 : kScratch);
    z_stream z{};
    if (inflateInit(&z) != Z_OK) throw Error(where_ + ": zlib inflateInit failed");
    z.next_in = raw_.data();
    z.avail_in = static_cast<uInt>(raw_.size());
    int rc = Z_OK;
    do {
      z.next_out = inflated_.data() + (whole ? z.total_out : 0);
      z.avail_out = static_cast<uInt>(whole ? inflated_.size() - z.total_out : inflated_.size());
      rc = inflate(&z, Z_NO_FLUSH);
    } while (rc == Z_OK && z.total_out <= chunk_bytes_ && (z.avail_in > 0 || z.avail_out == 0) &&
             !(whole && z.total_out == inflated_.size()));
    got = static_cast<std::size_t>(z.total_out);
    const std::string why = z.msg ? std::string(z.msg) : "error " + std::to_string(rc);
    inflateEnd(&z);
    if (rc != Z_STREAM_END && got <= chunk_bytes_)  // (got > chunk_bytes_: too long, reported below)
      throw Error(where_ + ": the compressed chunk at " + chunk_name + " does not inflate (zlib: " +
                  why + "): the file is damaged");
  }
  if (got != chunk_bytes_)
    throw Error(where_ + ": the chunk at " + chunk_name + " holds " + std::to_string(got) +
                " bytes, expected " + std::to_string(chunk_bytes_) + ": the file is damaged");
  *shuffled = shuffle_bit_ != 0 && elem_bytes_ > 1 && (mask & shuffle_bit_) == 0;
  return deflated ? inflated_ : raw_;
}

bool ChunkCheck::read_whole_chunk(const hsize_t* offset, std::vector<unsigned char>& bytes) {
  const Hdf5Api& h = hdf5_api();
  if (!active_) return false;
  const std::size_t rank = dims_.size();
  std::vector<hsize_t> index(rank), start(offset, offset + rank);
  std::size_t flat = 0;
  std::string name = "[";
  for (std::size_t d = 0; d < rank; ++d) {
    if (offset[d] % chunk_[d] != 0 || offset[d] + chunk_[d] > dims_[d]) return false;
    index[d] = offset[d] / chunk_[d];
    flat = flat * static_cast<std::size_t>((dims_[d] + chunk_[d] - 1) / chunk_[d]) + static_cast<std::size_t>(index[d]);
    name += (d ? ", " : "") + std::to_string(offset[d]);
  }
  name += "]";
  hsize_t stored = 0;
  if (h.H5Dget_chunk_storage_size(ds_, start.data(), &stored) < 0 || stored == 0) return false;  // fill value: HDF5's
  bool shuffled = false;
  const std::vector<unsigned char>& decoded = load_chunk(start, name, &shuffled, true);
  if (flat < checked_.size()) checked_[flat] = 1;
  bytes.resize(chunk_bytes_);
  if (!shuffled) {
    std::copy(decoded.begin(), decoded.begin() + static_cast<std::ptrdiff_t>(chunk_bytes_), bytes.begin());
    return true;
  }
  // HDF5's shuffle stores byte b of every element together (plane b); undo it.
  const std::size_t n = chunk_bytes_ / elem_bytes_;
  for (std::size_t b = 0; b < elem_bytes_; ++b) {
    const unsigned char* plane = decoded.data() + b * n;
    for (std::size_t k = 0; k < n; ++k) bytes[k * elem_bytes_ + b] = plane[k];
  }
  return true;
}

}  // namespace shakelab::core
