// Shared test fixtures: the shipped configs and hand-made controller tables.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "ipwalk/io.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/table.hpp"

namespace ipwalk::testing {

inline std::string source_path(const std::string& relative) { return std::string(IPWALK_SOURCE_DIR) + "/" + relative; }

inline Config paper_config() { return load_config(source_path("grids/ranger-paper.yaml")); }

/// The message of the InputError that `read()` raises ("" if none).
template <typename Read>
std::string input_error_of(Read&& read) {
  try {
    read();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

/// The paper's walker with tiny disturbance bounds.
inline Config conservative_config() {
  Config c = paper_config();
  c.disturbance = Disturbance{0.001, 0.01, 0.001, 0.005};
  return c;
}

/// A constant-control table: the same push-off and step angle everywhere.
inline ControllerTable constant_table(const Config& c, double push_off, double step_angle) {
  return ControllerTable({0.0, c.limits.speed_max}, {push_off, push_off}, {step_angle, step_angle});
}

/// A hand-made deadbeat controller at a fixed step angle: per node, the
/// push-off whose nominal step lands on the target (eq. 2 solved for p),
/// clipped to [0, 80 % of the heel-strike limit of eq. 5].
inline ControllerTable deadbeat_table(const Config& c, double target, double step_angle, int nodes) {
  std::vector<double> speeds, push, angle;
  const StepGeometry<double> g = step_geometry(step_angle, c.walker.leg_length, c.walker);
  for (int k = 0; k < nodes; ++k) {
    const double w = c.limits.speed_max * k / (nodes - 1);
    const double minus = swing_down(w, g).speed_minus;
    const double plus_needed = std::sqrt(target * target + g.drop);
    const double p = (plus_needed - minus * g.cos_twice) * g.mass_leg / g.sin_twice;
    const double heel_limit = g.mass_leg * minus * g.sin_twice / g.cos_twice;
    speeds.push_back(w);
    push.push_back(std::clamp(p, 0.0, std::min(c.limits.push_off_max, 0.8 * heel_limit)));
    angle.push_back(step_angle);
  }
  return ControllerTable(speeds, push, angle);
}

/// Compiles `dir`/main.c as strict C99 with the project's C compiler into
/// `dir`/main; the executable's path, or "" (with the command in `command`).
inline std::string compile_c99(const std::filesystem::path& dir, std::string& command, const std::string& flags = "") {
  const std::string exe = (dir / "main").string();
  command = std::string(IPWALK_C_COMPILER) + " -std=c99 -Wall -Werror -pedantic " + flags + " -o " + exe + " " +
            (dir / "main.c").string();
  return std::system(command.c_str()) == 0 ? exe : std::string();
}

}  // namespace ipwalk::testing
