// How a long computation tells its caller how far it is, and when to stop.
// A time limit becomes a deadline when the work starts; past it, work not yet
// started is left undone and reported as unknown, never as an answer. A
// progress report is told each stage's share done (the CLI shows it on a
// terminal); the results never depend on either.
#pragma once

#include <atomic>
#include <chrono>
#include <cstddef>
#include <functional>
#include <string>
#include <string_view>

namespace ipwalk {

/// Called with a stage's name and the share of it done, in [0, 1], from any
/// worker thread (it must be thread-safe). Empty: nobody listens.
using ProgressReport = std::function<void(std::string_view stage, double done)>;

/// A time limit in seconds (0: none), counted from construction.
class Deadline {
 public:
  static constexpr double kMaxSeconds = 1e7;
  /// Throws InputError naming `command` and the value outside [0, kMaxSeconds].
  Deadline(double seconds, std::string_view command);
  bool passed() const { return std::chrono::steady_clock::now() > when_; }
  std::chrono::steady_clock::time_point when() const { return when_; }
  /// A time limit for a part of the work: what is left (0 where there is no
  /// limit; a nanosecond once it has passed, so the part stops at once).
  double seconds_left() const;

 private:
  std::chrono::steady_clock::time_point when_;
};

/// Counts the items of one stage as they are done (from any thread) and
/// reports each whole percent; reports 0 at the start.
class StageProgress {
 public:
  StageProgress(const ProgressReport& report, std::string stage, std::size_t total);
  void done(std::size_t items = 1);

 private:
  const ProgressReport& report_;
  std::string stage_;
  std::size_t total_;
  std::atomic<std::size_t> done_{0};
  std::atomic<long> percent_{-1};
};

}  // namespace ipwalk
