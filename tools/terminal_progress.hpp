// Progress of a long command on stderr, on a terminal only: one line,
// rewritten in place at most ten times a second, cleared before the command
// prints its answer. Redirected, it writes nothing.
#pragma once

#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>
#include <string_view>

#include <unistd.h>

#include "ipwalk/progress.hpp"

class TerminalProgress {
 public:
  TerminalProgress() : enabled_(isatty(STDERR_FILENO) == 1) {}
  ~TerminalProgress() { clear(); }
  TerminalProgress(const TerminalProgress&) = delete;
  TerminalProgress& operator=(const TerminalProgress&) = delete;

  /// The report to hand to the library (empty when stderr is not a terminal).
  ipwalk::ProgressReport report() {
    if (!enabled_) return {};
    return [this](std::string_view stage, double done) { show(stage, done); };
  }

  /// Removes the line (before the answer is printed).
  void clear() {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (shown_) std::fputs("\r\033[K", stderr);
    std::fflush(stderr);
    shown_ = false;
  }

 private:
  void show(std::string_view stage, double done) {
    const std::lock_guard<std::mutex> lock(mutex_);
    const auto now = std::chrono::steady_clock::now();
    if (shown_ && stage == stage_ && done < 1.0 && now - last_ < std::chrono::milliseconds(100)) return;
    std::fprintf(stderr, "\r\033[K%.*s: %3.0f %%", static_cast<int>(stage.size()), stage.data(), 100.0 * done);
    std::fflush(stderr);
    stage_ = std::string(stage);
    last_ = now;
    shown_ = true;
  }

  bool enabled_;
  bool shown_ = false;
  std::mutex mutex_;
  std::string stage_;
  std::chrono::steady_clock::time_point last_{};
};
