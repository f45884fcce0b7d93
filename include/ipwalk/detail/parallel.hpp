// Internal: a deterministic parallel loop. Work item i always produces the
// same result whatever the thread count, because callers write item i's
// result to slot i and derive any randomness from i.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace ipwalk::detail {

/// The most threads (or worker processes) any loop uses: more only cost
/// memory and start-up, and results never depend on the count.
inline constexpr int kMaxThreads = 256;

inline int resolve_threads(int threads) {
  if (threads > 0) return std::min(threads, kMaxThreads);
  const unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : std::min(static_cast<int>(hw), kMaxThreads);
}

/// Calls fn(i) for i in [0, n) on up to `threads` threads (0 = all cores).
/// Items are handed out dynamically; the first exception is rethrown. A
/// thread that cannot be created is done without: the work runs on those
/// that were (at least the calling one).
template <typename Fn>
void parallel_for(std::size_t n, int threads, Fn&& fn) {
  const auto count = static_cast<std::size_t>(std::max(1, resolve_threads(threads)));
  if (count == 1 || n < 2) {
    for (std::size_t i = 0; i < n; ++i) fn(i);
    return;
  }
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  const auto worker = [&] {
    for (std::size_t i = next++; i < n; i = next++) {
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        next = n;
      }
    }
  };
  std::vector<std::thread> pool;
  try {
    pool.reserve(std::min(count, n));
    for (std::size_t t = 1; t < std::min(count, n); ++t) pool.emplace_back(worker);
  } catch (const std::exception&) {
    // std::system_error (no more threads) or std::bad_alloc: carry on with the pool as it is.
  }
  worker();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

/// splitmix64's increment (the golden ratio in 64 bits).
inline constexpr std::uint64_t kSplitMixGamma = 0x9E3779B97F4A7C15ULL;

/// splitmix64's output mix, templated on the word type so that a SIMD type of
/// 64-bit lanes (the simulator's vector path) hashes with the same function.
template <typename U>
U splitmix64_mix(U z) {
  z = (z ^ (z >> 30)) * U(0xBF58476D1CE4E5B9ULL);
  z = (z ^ (z >> 27)) * U(0x94D049BB133111EBULL);
  return z ^ (z >> 31);
}

/// A well-mixed 64-bit seed for stream `index` of master seed `seed`
/// (splitmix64's index-th output): a hash of (seed, index), so streams can be
/// drawn in any order.
inline std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t index) {
  return splitmix64_mix<std::uint64_t>(seed + kSplitMixGamma * (index + 1));
}

}  // namespace ipwalk::detail
