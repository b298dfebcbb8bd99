// SPDX-License-Identifier: MIT
#pragma once
// fn(i, tid) for i in [0, count) on up to `threads` threads (tid in
// [0, threads)), tasks handed out one at a time; serial when threads <= 1
// or count < 16 (a thread start costs more than a few tasks). The offline
// layer's only thread pool (mp-QP levels, table building).

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

namespace empc::offline::internal {

template <class Fn>
void ParallelFor(int threads, int count, Fn&& fn) {
  if (threads <= 1 || count < 16) {
    for (int i = 0; i < count; ++i) fn(i, 0);
    return;
  }
  std::atomic<int> next{0};
  auto body = [&](int tid) {
    for (;;) {
      const int i = next.fetch_add(1);
      if (i >= count) break;
      fn(i, tid);
    }
  };
  std::vector<std::thread> pool;
  const int t = std::min(threads, count);
  for (int i = 1; i < t; ++i) pool.emplace_back(body, i);
  body(0);
  for (auto& th : pool) th.join();
}

// fn(i, tid) for i in [0, count), handed out `chunk` indices at a time (one
// atomic step per chunk: for many cheap items).
template <class Fn>
void ParallelForChunks(int threads, int count, int chunk, Fn&& fn) {
  const int chunks = (count + chunk - 1) / chunk;
  ParallelFor(threads, chunks, [&](int c, int tid) {
    for (int i = c * chunk; i < std::min(count, (c + 1) * chunk); ++i) fn(i, tid);
  });
}

// The element-wise sum of per-thread arrays of equal size (counts kept per
// thread and summed after: the same result on any number of threads).
template <class T>
std::vector<T> SumPerThread(const std::vector<std::vector<T>>& per_thread) {
  std::vector<T> sum(per_thread.empty() ? 0 : per_thread[0].size(), T{});
  for (const std::vector<T>& v : per_thread)
    for (std::size_t i = 0; i < sum.size(); ++i) sum[i] += v[i];
  return sum;
}

}  // namespace empc::offline::internal
