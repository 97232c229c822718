#pragma once
// Deterministic parallel loops: work is cut into chunks whose boundaries depend on the problem only, never
// on the thread count, and every output is owned by one chunk; reductions sum the per-chunk partials in
// chunk order. So 1 thread and N threads give bit-identical results (DESIGN §5).
//
// The loops run on a ThreadPool whose workers live as long as the pool (one per Solver), so a stage costs
// a wake-up and a join on a condition variable, not a thread creation per stage and iteration.

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

namespace dynavig::solver {

class ThreadPool {
 public:
  // num_threads counts the calling thread: the pool starts num_threads - 1 workers.
  explicit ThreadPool(int num_threads) {
    for (int t = 1; t < num_threads; ++t) workers_.emplace_back([this] { work(); });
  }
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    start_.notify_all();
    for (auto& worker : workers_) worker.join();
  }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int num_threads() const { return int(workers_.size()) + 1; }

  // Calls fn(begin, end) for consecutive ranges of `chunk` items covering [0, count), on up to
  // `max_threads` threads (the calling thread included); returns when every range is done.
  template <typename Fn>
  void run(int max_threads, int count, int chunk, const Fn& fn) {
    if (count <= 0) return;
    const int num_chunks = (count + chunk - 1) / chunk;
    const int helpers = std::min({int(workers_.size()), max_threads - 1, num_chunks - 1});
    if (helpers <= 0) {
      for (int c = 0; c < num_chunks; ++c) fn(c * chunk, std::min(count, (c + 1) * chunk));
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = Job{&fn, [](const void* f, int begin, int end) { (*static_cast<const Fn*>(f))(begin, end); }, count, chunk,
                 num_chunks};
      next_.store(0);
      helpers_wanted_ = helpers;
      busy_ = helpers;
      ++generation_;
    }
    start_.notify_all();
    drain();
    std::unique_lock<std::mutex> lock(mutex_);
    // Every chunk is taken: helpers that have not woken up yet (descheduled on a busy machine) are not
    // waited for; they find helpers_wanted_ at 0 and go back to sleep. Only those inside drain() are.
    busy_ -= helpers_wanted_;
    helpers_wanted_ = 0;
    done_.wait(lock, [this] { return busy_ == 0; });
  }

 private:
  struct Job {
    const void* fn = nullptr;
    void (*call)(const void*, int, int) = nullptr;
    int count = 0, chunk = 1, num_chunks = 0;
  };

  // Takes chunks until none is left. job_ is written under the mutex before the workers are woken and
  // not again before they have all reported back, so reading it here without the lock is safe.
  void drain() {
    for (int c = next_.fetch_add(1); c < job_.num_chunks; c = next_.fetch_add(1)) {
      job_.call(job_.fn, c * job_.chunk, std::min(job_.count, (c + 1) * job_.chunk));
    }
  }

  void work() {
    std::uint64_t seen = 0;
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      start_.wait(lock, [&] { return stop_ || (generation_ != seen && helpers_wanted_ > 0); });
      if (stop_) return;
      seen = generation_;
      --helpers_wanted_;
      lock.unlock();
      drain();
      lock.lock();
      if (--busy_ == 0) done_.notify_one();
    }
  }

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  Job job_;
  std::atomic<int> next_{0};
  int helpers_wanted_ = 0;
  int busy_ = 0;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
};

// fn(begin, end) over chunks of [0, count) on `pool` (up to max_threads threads), or on the calling
// thread alone when pool is null.
template <typename Fn>
void parallel_for_chunks(ThreadPool* pool, int max_threads, int count, int chunk, const Fn& fn) {
  if (pool) {
    pool->run(max_threads, count, chunk, fn);
    return;
  }
  for (int begin = 0; begin < count; begin += chunk) fn(begin, std::min(count, begin + chunk));
}

// Sum over [0, count) of fn(begin, end) partials, taken in chunk order: independent of the thread count.
template <typename Scalar, typename Fn>
Scalar parallel_sum(ThreadPool* pool, int max_threads, int count, int chunk, const Fn& fn, std::vector<Scalar>& partials) {
  const int num_chunks = count > 0 ? (count + chunk - 1) / chunk : 0;
  partials.assign(num_chunks, Scalar(0));
  parallel_for_chunks(pool, max_threads, count, chunk,
                      [&](int begin, int end) { partials[begin / chunk] = fn(begin, end); });
  Scalar total(0);
  for (const Scalar& p : partials) total += p;
  return total;
}

}  // namespace dynavig::solver
