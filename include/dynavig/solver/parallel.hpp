#pragma once
// Deterministic parallel loops: work is cut into chunks whose boundaries depend on the problem only, never
// on the thread count, and every output is owned by one chunk; reductions sum the per-chunk partials in
// chunk order. So 1 thread and N threads give bit-identical results (DESIGN §5).

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

namespace dynavig::solver {

// Calls fn(begin, end) for consecutive ranges of `chunk` items covering [0, count), on up to
// `num_threads` threads (the calling thread included).
template <typename Fn>
void parallel_for_chunks(int num_threads, int count, int chunk, const Fn& fn) {
  if (count <= 0) return;
  const int num_chunks = (count + chunk - 1) / chunk;
  const int threads = std::max(1, std::min(num_threads, num_chunks));
  if (threads == 1) {
    for (int c = 0; c < num_chunks; ++c) fn(c * chunk, std::min(count, (c + 1) * chunk));
    return;
  }
  std::atomic<int> next{0};
  auto worker = [&]() {
    for (int c = next.fetch_add(1); c < num_chunks; c = next.fetch_add(1)) {
      fn(c * chunk, std::min(count, (c + 1) * chunk));
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& thread : pool) thread.join();
}

// Sum over [0, count) of fn(begin, end) partials, taken in chunk order: independent of the thread count.
template <typename Scalar, typename Fn>
Scalar parallel_sum(int num_threads, int count, int chunk, const Fn& fn, std::vector<Scalar>& partials) {
  const int num_chunks = count > 0 ? (count + chunk - 1) / chunk : 0;
  partials.assign(num_chunks, Scalar(0));
  parallel_for_chunks(num_threads, count, chunk, [&](int begin, int end) { partials[begin / chunk] = fn(begin, end); });
  Scalar total(0);
  for (const Scalar& p : partials) total += p;
  return total;
}

}  // namespace dynavig::solver
