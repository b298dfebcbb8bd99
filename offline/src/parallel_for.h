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

}  // namespace empc::offline::internal
