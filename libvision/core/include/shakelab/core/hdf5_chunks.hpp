#pragma once
// A defence against a libhdf5 1.10 heap overflow on damaged compressed chunks
// (issue 15, found by fuzz_frames; tests/fuzz/known/README.md): when a deflated
// chunk inflates to fewer bytes than the chunk holds, HDF5 1.10.8 (Debian 12)
// copies the full chunk size out of the shorter buffer. Before HDF5 decodes a
// chunk, ChunkCheck reads it raw (H5Dread_chunk), inflates it with zlib and refuses
// it, naming the dataset and the chunk, unless it inflates to exactly the chunk's
// size. Each chunk is checked once per ChunkCheck (the first read that touches it).
//
// Scope: chunked datasets whose filter pipeline is deflate last, with only
// size-preserving filters (shuffle) before it, i.e. every dataset shakelab writes.
// A chunked dataset with no filters is refused at construction when it stores fewer
// bytes than its allocated chunks hold (a damaged pipeline; fuzz_checkpoint), and is
// otherwise left to HDF5, as are other layouts and pipelines (active() is false).
// Cost: each chunk is inflated twice (here and by HDF5), unless the caller takes the
// checked bytes with read_whole_chunk() instead of reading through HDF5.
#include "shakelab/core/hdf5_handle.hpp"

#include <string>
#include <vector>

namespace shakelab::core {

class ChunkCheck {
 public:
  ChunkCheck() = default;
  // `where` names the dataset in messages ("dataset '/frames' of 'movie.h5'").
  // `ds`: an open dataset, kept open by the caller while the check is used.
  ChunkCheck(hid_t ds, std::string where);
  bool active() const { return active_; }
  // The chunk's shape (empty when inactive) and its element size in bytes.
  const std::vector<hsize_t>& chunk_dims() const { return chunk_; }
  std::size_t element_bytes() const { return elem_bytes_; }
  // Checks every chunk that the hyperslab [offset, offset + count) touches;
  // throws shakelab::Error for a damaged chunk.
  void check(const hsize_t* offset, const hsize_t* count);
  // The whole dataset.
  void check_all();
  // Checks the chunk that starts at `offset` and, when it lies wholly inside the
  // dataset, puts its decoded bytes (inflated, shuffle undone; the file's element
  // type, row-major) in `bytes` and returns true, so the caller need not have HDF5
  // inflate it again. Returns false (bytes untouched) when inactive or `offset` is
  // not the start of a whole chunk. Throws shakelab::Error for a damaged chunk.
  bool read_whole_chunk(const hsize_t* offset, std::vector<unsigned char>& bytes);

 private:
  void check_chunk(const std::vector<hsize_t>& chunk_index);
  // Unfiltered chunked datasets: throws when the dataset stores fewer bytes than its
  // allocated chunks hold (a damaged pipeline or index).
  void refuse_short_unfiltered_storage() const;
  // Reads and inflates the chunk at `offset` (its name for messages). With `keep`,
  // returns the decoded bytes: `inflated_` or `raw_` (still shuffled when *shuffled
  // is set); without, only checks (the returned bytes are not the chunk).
  const std::vector<unsigned char>& load_chunk(const std::vector<hsize_t>& offset, const std::string& name,
                                               bool* shuffled, bool keep);
  hid_t ds_ = -1;
  std::string where_;
  bool active_ = false;
  unsigned deflate_bit_ = 0;  // bit of the deflate filter in H5Dread_chunk's filter mask
  unsigned shuffle_bit_ = 0;  // bit of the shuffle filter (0: no shuffle in the pipeline)
  std::size_t elem_bytes_ = 0;
  std::vector<hsize_t> dims_, chunk_;
  std::size_t chunk_bytes_ = 0;
  hsize_t file_bytes_ = 0;  // the file's size: no chunk stores more
  std::vector<unsigned char> checked_;  // per chunk, in row-major chunk order
  std::vector<unsigned char> raw_, inflated_;
};

}  // namespace shakelab::core
