#include "ipwalk/progress.hpp"

#include <algorithm>
#include <sstream>

#include "ipwalk/model.hpp"

namespace ipwalk {

Deadline::Deadline(double seconds, std::string_view command) {
  if (!(seconds >= 0.0 && seconds <= kMaxSeconds)) {
    std::ostringstream message;
    message << command << ": --time-limit " << seconds << " must lie in [0, 1e7] seconds";
    throw InputError(message.str());
  }
  const auto now = std::chrono::steady_clock::now();
  when_ = seconds > 0.0 ? now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(seconds))
                        : std::chrono::steady_clock::time_point::max();
}

double Deadline::seconds_left() const {
  if (when_ == std::chrono::steady_clock::time_point::max()) return 0.0;
  const double left = std::chrono::duration<double>(when_ - std::chrono::steady_clock::now()).count();
  return std::max(left, 1e-9);
}

StageProgress::StageProgress(const ProgressReport& report, std::string stage, std::size_t total)
    : report_(report), stage_(std::move(stage)), total_(total) {
  if (report_) {
    percent_ = 0;
    report_(stage_, 0.0);
  }
}

void StageProgress::done(std::size_t items) {
  if (!report_) return;
  const std::size_t now = done_.fetch_add(items) + items;
  const long percent = total_ == 0 ? 100 : static_cast<long>(100 * std::min(now, total_) / total_);
  long seen = percent_.load();
  // One report per whole percent, by whichever thread gets there first.
  while (percent > seen) {
    if (percent_.compare_exchange_weak(seen, percent)) {
      report_(stage_, static_cast<double>(percent) / 100.0);
      return;
    }
  }
}

}  // namespace ipwalk
