#pragma once
// The one FFTW wrapper of shakelab: RAII single-precision plans and aligned
// buffers, made and destroyed under the single process-wide planner lock.
//
// FFTW's planner (plan creation and destruction) is not thread-safe; executing a
// plan is, with the new-array execute functions on buffers of the plan's alignment
// (fftwf_execute_dft_r2c etc., or fftwf_execute on buffers no other thread uses).
// So every plan in the process must be made through this header: PIV correlation
// planes and the symmetry spectra use it, and a PIV analyser and a symmetry
// analysis may then plan on two threads at once.
#include <fftw3.h>

#include <cstddef>
#include <mutex>
#include <string>
#include <type_traits>

#include "shakelab/core/error.hpp"

namespace shakelab::core {

// The lock every FFTW planner call in the process takes.
std::mutex& fftw_planner_mutex();

// Aligned FFTW buffer of n elements of float or fftwf_complex (fftwf_alloc_*).
template <class T>
class FftwBuffer {
 public:
  explicit FftwBuffer(std::size_t n) : n_(n) {
    if constexpr (std::is_same_v<T, float>)
      data_ = fftwf_alloc_real(n);
    else
      data_ = fftwf_alloc_complex(n);
    if (!data_) throw Error("FFTW buffer of " + std::to_string(n) + " values: out of memory");
  }
  ~FftwBuffer() { fftwf_free(data_); }
  FftwBuffer(const FftwBuffer&) = delete;
  FftwBuffer& operator=(const FftwBuffer&) = delete;
  T* data() const { return data_; }
  std::size_t size() const { return n_; }

 private:
  std::size_t n_;
  T* data_ = nullptr;
};
using RealBuffer = FftwBuffer<float>;
using ComplexBuffer = FftwBuffer<fftwf_complex>;

// An FFTW plan, made under the planner lock, destroyed under it. Move-only.
class FftwPlan {
 public:
  // Real-to-complex 1-D of n points; complex-to-real / real-to-complex 2-D of
  // n0 x n1 (row-major). `in`/`out` fix the alignment the plan may assume; flags
  // e.g. FFTW_ESTIMATE, FFTW_MEASURE (MEASURE overwrites the buffers).
  static FftwPlan r2c_1d(int n, float* in, fftwf_complex* out, unsigned flags);
  static FftwPlan r2c_2d(int n0, int n1, float* in, fftwf_complex* out, unsigned flags);
  static FftwPlan c2r_2d(int n0, int n1, fftwf_complex* in, float* out, unsigned flags);

  FftwPlan() = default;
  ~FftwPlan();
  FftwPlan(FftwPlan&& o) noexcept : plan_(o.plan_) { o.plan_ = nullptr; }
  FftwPlan& operator=(FftwPlan&& o) noexcept;
  FftwPlan(const FftwPlan&) = delete;
  FftwPlan& operator=(const FftwPlan&) = delete;
  fftwf_plan get() const { return plan_; }
  explicit operator bool() const { return plan_ != nullptr; }

 private:
  explicit FftwPlan(fftwf_plan p) : plan_(p) {}
  void reset();
  fftwf_plan plan_ = nullptr;
};

// How many plans have been made through FftwPlan in this process (for tests).
long fftw_plans_made();

}  // namespace shakelab::core
