#include "worker_pool.hpp"

#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace shakelab::piv::detail {
namespace {

// One call's tasks: how many are still running, and the first error.
struct Batch {
  const std::function<void(int)>* work = nullptr;
  int left = 0;
  std::exception_ptr error;
};

class Pool {
 public:
  ~Pool() {
    {
      std::lock_guard<std::mutex> lock(m_);
      stop_ = true;
    }
    work_cv_.notify_all();
    for (auto& t : threads_) t.join();
  }

  void run(int threads, const std::function<void(int)>& work) {
    Batch b;
    b.work = &work;
    b.left = threads - 1;
    {
      std::lock_guard<std::mutex> lock(m_);
      for (int t = 1; t < threads; ++t) queue_.push_back({&b, t});
      // Enough parked threads for every task waiting (tasks never wait on tasks, so
      // any number would finish; this many run them at once).
      while (idle_ < static_cast<int>(queue_.size())) {
        threads_.emplace_back([this] { loop(); });
        ++idle_;
      }
    }
    work_cv_.notify_all();
    std::exception_ptr mine;
    try {
      work(0);
    } catch (...) {
      mine = std::current_exception();
    }
    std::unique_lock<std::mutex> lock(m_);
    done_cv_.wait(lock, [&] { return b.left == 0; });
    if (mine) std::rethrow_exception(mine);
    if (b.error) std::rethrow_exception(b.error);
  }

 private:
  struct Task {
    Batch* batch;
    int index;
  };
  void loop() {
    std::unique_lock<std::mutex> lock(m_);
    for (;;) {
      work_cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stop_
      const Task task = queue_.front();
      queue_.pop_front();
      --idle_;
      lock.unlock();
      std::exception_ptr err;
      try {
        (*task.batch->work)(task.index);
      } catch (...) {
        err = std::current_exception();
      }
      lock.lock();
      ++idle_;
      if (err && !task.batch->error) task.batch->error = err;
      if (--task.batch->left == 0) done_cv_.notify_all();
    }
  }

  std::mutex m_;
  std::condition_variable work_cv_, done_cv_;
  std::deque<Task> queue_;
  std::vector<std::thread> threads_;
  int idle_ = 0;
  bool stop_ = false;
};

}  // namespace

void run_on_workers(int threads, const std::function<void(int)>& work) {
  if (threads <= 1) {
    work(0);
    return;
  }
  static Pool pool;
  pool.run(threads, work);
}

}  // namespace shakelab::piv::detail
