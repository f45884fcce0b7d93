#include "ipwalk/advice.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace ipwalk {

std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

std::optional<std::string> nearest(const std::string& word, const std::vector<std::string>& candidates,
                                   std::size_t max_distance) {
  std::optional<std::string> best;
  std::size_t best_distance = max_distance + 1;
  for (const std::string& c : candidates) {
    const std::size_t d = edit_distance(word, c);
    if (d < best_distance) {
      best = c;
      best_distance = d;
    }
  }
  return best;
}

namespace {

std::string shown(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

/// "key 'k' = v unit is <why>: <hint>"
std::string warning(const std::string& key, double value, const std::string& unit, const std::string& why,
                    const std::string& hint) {
  return "key '" + key + "' = " + shown(value) + " " + unit + " " + why + ": " + hint;
}

}  // namespace

std::vector<std::string> implausible_values(const Config& config) {
  std::vector<std::string> out;
  const Walker& w = config.walker;
  const Limits& l = config.limits;
  const Disturbance& d = config.disturbance;
  if (w.mass > 1000.0) {
    out.push_back(warning("walker.mass", w.mass, "kg", "is more than 1000 kg",
                          "grams instead of kilograms? (SI units: kg)"));
  }
  if (w.leg_length > 10.0) {
    out.push_back(warning("walker.leg_length", w.leg_length, "m", "is longer than 10 m",
                          "centimetres or millimetres instead of metres? (SI units: m)"));
  }
  if (w.gravity < 1.0 || w.gravity > 100.0) {
    out.push_back(warning("walker.gravity", w.gravity, "m/s^2", "is outside [1, 100] m/s^2",
                          "cm/s^2 or g instead of m/s^2? (Earth: 9.81)"));
  }
  // Above sqrt(g / l) every step leaves the ground (the flight limit of a
  // pendulum at mid-stance): a speed range far beyond it is a unit mistake.
  const double flight = std::sqrt(w.gravity / w.leg_length);
  if (l.speed_max > 2.0 * flight) {
    out.push_back(warning("limits.speed_max", l.speed_max, "rad/s",
                          "is more than twice sqrt(g / l) = " + shown(flight) + " rad/s, beyond which every step flies",
                          "deg/s instead of rad/s, or a forward speed in m/s? (the stance leg's angular speed)"));
  }
  // D holds half-widths: one above half of its range is likely the full range.
  const auto half_width = [&](const std::string& key, double value, double range, const std::string& range_key,
                              const std::string& unit) {
    if (value > 0.5 * range) {
      out.push_back(warning(key, value, unit, "is more than half of " + range_key + " = " + shown(range),
                            "the full width instead of the half-width of the error? (the paper: 5 % of the range)"));
    }
  };
  half_width("disturbance.leg_length", d.leg_length, w.leg_length, "walker.leg_length", "m");
  half_width("disturbance.push_off", d.push_off, l.push_off_max, "limits.push_off_max", "kg m/s");
  half_width("disturbance.step_angle", d.step_angle, l.step_angle_max, "limits.step_angle_max", "rad");
  half_width("disturbance.speed", d.speed, l.speed_max, "limits.speed_max", "rad/s");
  return out;
}

}  // namespace ipwalk
