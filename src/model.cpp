#include "ipwalk/model.hpp"

namespace ipwalk {

std::string_view to_string(FailureMode mode) {
  switch (mode) {
    case FailureMode::flight_early: return "flight_early";
    case FailureMode::heel_strike: return "heel_strike";
    case FailureMode::flight_late: return "flight_late";
    case FailureMode::fall_back: return "fall_back";
  }
  return "unknown";
}

std::optional<FailureMode> failure_mode_from_string(std::string_view name) {
  for (FailureMode mode : kFailureModes)
    if (to_string(mode) == name) return mode;
  return std::nullopt;
}

}  // namespace ipwalk
