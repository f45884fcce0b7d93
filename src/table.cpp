#include "ipwalk/table.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>

namespace ipwalk {
namespace {

[[noreturn]] void fail(const std::string& source, const std::string& what) {
  throw InputError(source + ": " + what);
}

/// "row 3, column 'p' = 1.5", or "line 5 (row 3), ..." where the file line is known.
std::string describe_row(const char* column, std::size_t row, double value, const std::vector<std::size_t>& lines) {
  std::ostringstream out;
  out.precision(17);
  if (row < lines.size()) out << "line " << lines[row] << " (row " << (row + 1) << ")";
  else out << "row " << (row + 1);
  out << ", column '" << column << "' = " << value;
  return out.str();
}

bool is_evenly_spaced(const std::vector<double>& speeds) {
  const double spacing = (speeds.back() - speeds.front()) / static_cast<double>(speeds.size() - 1);
  for (std::size_t k = 0; k < speeds.size(); ++k) {
    if (std::abs(speeds[k] - (speeds.front() + spacing * static_cast<double>(k))) > 1e-9 * spacing) return false;
  }
  return true;
}

}  // namespace

const char* to_string(Arithmetic a) { return a == Arithmetic::binary32 ? "float" : "double"; }

double interpolation_rounding(double largest, Arithmetic arithmetic) {
  if (arithmetic == Arithmetic::binary32) {
    return 16.0 * static_cast<double>(std::numeric_limits<float>::epsilon()) * largest +
           4.0 * static_cast<double>(std::numeric_limits<float>::denorm_min());
  }
  return 16.0 * std::numeric_limits<double>::epsilon() * largest + 4.0 * std::numeric_limits<double>::denorm_min();
}

std::vector<double> evenly_spaced(double hi, int n) {
  std::vector<double> v(static_cast<std::size_t>(std::max(n, 0)));
  for (int k = 0; k < n; ++k) v[static_cast<std::size_t>(k)] = (k + 1 == n) ? hi : n == 1 ? 0.0 : hi * k / (n - 1);
  return v;
}

ControllerTable::ControllerTable(std::vector<double> speeds, std::vector<double> push_off,
                                 std::vector<double> step_angle, const std::string& source,
                                 std::vector<std::size_t> lines)
    : speeds_(std::move(speeds)), push_off_(std::move(push_off)), step_angle_(std::move(step_angle)),
      lines_(std::move(lines)) {
  const auto row_value = [&](const char* column, std::size_t row, double value) {
    return describe_row(column, row, value, lines_);
  };
  if (speeds_.size() != push_off_.size() || speeds_.size() != step_angle_.size()) {
    fail(source, "columns 'omega', 'p', 'phi' have different lengths (" +
                     std::to_string(speeds_.size()) + ", " + std::to_string(push_off_.size()) +
                     ", " + std::to_string(step_angle_.size()) + ")");
  }
  if (speeds_.size() < 2) {
    fail(source, "a controller table needs at least 2 rows, got " + std::to_string(speeds_.size()));
  }
  for (std::size_t k = 0; k < speeds_.size(); ++k) {
    if (!std::isfinite(speeds_[k])) fail(source, row_value("omega", k, speeds_[k]) + " is not finite");
    if (!std::isfinite(push_off_[k])) fail(source, row_value("p", k, push_off_[k]) + " is not finite");
    if (!std::isfinite(step_angle_[k])) fail(source, row_value("phi", k, step_angle_[k]) + " is not finite");
    if (k > 0 && !(speeds_[k] > speeds_[k - 1])) {
      fail(source, row_value("omega", k, speeds_[k]) +
                       " is not greater than the previous speed (speeds must strictly increase)");
    }
    if (k > 0) {
      for (const auto& [name, column] : {std::pair<const char*, const std::vector<double>*>{"omega", &speeds_},
                                         {"p", &push_off_}, {"phi", &step_angle_}}) {
        if (!std::isfinite((*column)[k] - (*column)[k - 1])) {
          fail(source, row_value(name, k, (*column)[k]) + ": its difference from the previous row overflows");
        }
      }
    }
  }
  uniform_ = is_evenly_spaced(speeds_);
  inverse_spacing_ = static_cast<double>(speeds_.size() - 1) / (speeds_.back() - speeds_.front());
}

void ControllerTable::check_limits(const Limits& limits, const std::string& source) const {
  const auto row_value = [&](const char* column, std::size_t row, double value) {
    return describe_row(column, row, value, lines_);
  };
  for (std::size_t k = 0; k < size(); ++k) {
    if (push_off_[k] < 0.0 || push_off_[k] > limits.push_off_max) {
      fail(source, row_value("p", k, push_off_[k]) + " is outside [0, push_off_max = " +
                       std::to_string(limits.push_off_max) + "]");
    }
    if (step_angle_[k] < 0.0 || step_angle_[k] > limits.step_angle_max) {
      fail(source, row_value("phi", k, step_angle_[k]) + " is outside [0, step_angle_max = " +
                       std::to_string(limits.step_angle_max) + "]");
    }
  }
}

ControllerTable ControllerTable::in_binary32() const {
  const auto rounded = [](const std::vector<double>& v) {
    std::vector<double> out(v.size());
    for (std::size_t k = 0; k < v.size(); ++k) out[k] = static_cast<double>(static_cast<float>(v[k]));
    return out;
  };
  ControllerTable t(rounded(speeds_), rounded(push_off_), rounded(step_angle_), "the table rounded to float", lines_);
  t.arithmetic_ = Arithmetic::binary32;
  return t;
}

double ControllerTable::node_rounding(const std::vector<double>& values, std::size_t k0, std::size_t k1) const {
  double largest = 0.0;
  for (std::size_t k = k0; k <= k1 && k < values.size(); ++k) largest = std::max(largest, std::abs(values[k]));
  return interpolation_rounding(largest, arithmetic_);
}

ControlHull ControllerTable::hull(double lo, double hi) const {
  using boost::numeric::hull;
  // In float, the measured speed itself is rounded first: the hull covers
  // every float nearest some measurement of [lo, hi].
  if (arithmetic_ == Arithmetic::binary32) {
    lo = std::nextafter(static_cast<double>(static_cast<float>(lo)), -std::numeric_limits<double>::infinity());
    hi = std::nextafter(static_cast<double>(static_cast<float>(hi)), std::numeric_limits<double>::infinity());
  }
  const Control<Interval> a = at(Interval(lo, lo));
  const Control<Interval> b = at(Interval(hi, hi));
  Interval push = hull(a.push_off, b.push_off);
  Interval angle = hull(a.step_angle, b.step_angle);
  const auto first = std::upper_bound(speeds_.begin(), speeds_.end(), lo);
  const auto last = std::lower_bound(speeds_.begin(), speeds_.end(), hi);
  for (auto it = first; it < last; ++it) {
    const auto k = static_cast<std::size_t>(it - speeds_.begin());
    push = hull(push, Interval(push_off_[k]));
    angle = hull(angle, Interval(step_angle_[k]));
  }
  // The robot's own interpolation differs from the real-valued one by a few
  // roundings of the terms (ulps of the nodes, not of the hull's bounds: an
  // interpolant near 0 between large nodes errs by ulps of the nodes).
  // Nodes involved: those of the segments holding lo and hi, and between.
  const std::size_t k0 = segment(lo), k1 = segment(hi) + 1;
  const double push_rounding = node_rounding(push_off_, k0, k1), angle_rounding = node_rounding(step_angle_, k0, k1);
  using R = OutwardRounding;
  return {Interval(R::down(R::down(push.lower()) - push_rounding), R::up(R::up(push.upper()) + push_rounding)),
          Interval(R::down(R::down(angle.lower()) - angle_rounding), R::up(R::up(angle.upper()) + angle_rounding))};
}

ControlHull ControllerTable::slope_hull(double lo, double hi) const {
  using boost::numeric::hull;
  std::optional<ControlHull> h;
  const auto join = [&h](const Interval& push, const Interval& angle) {
    h = h ? ControlHull{hull(h->push_off, push), hull(h->step_angle, angle)} : ControlHull{push, angle};
  };
  const std::size_t last = speeds_.size() - 1;
  if (last == 0 || lo < speeds_.front() || hi > speeds_.back()) join(Interval(0.0), Interval(0.0));
  if (last > 0 && hi >= speeds_.front() && lo <= speeds_.back()) {
    const auto index = [&](double x) {
      const auto it = std::upper_bound(speeds_.begin(), speeds_.end(), x);
      return std::min(last - 1, static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, it - speeds_.begin() - 1)));
    };
    for (std::size_t k = index(lo); k <= index(hi); ++k) {
      const Interval run = Interval(speeds_[k + 1]) - Interval(speeds_[k]);
      join((Interval(push_off_[k + 1]) - Interval(push_off_[k])) / run,
           (Interval(step_angle_[k + 1]) - Interval(step_angle_[k])) / run);
    }
  }
  return *h;
}

Control<double> ControllerTable::steepest() const {
  const ControlHull h = slope_hull(speeds_.front(), speeds_.back());
  return {std::max(-h.push_off.lower(), h.push_off.upper()), std::max(-h.step_angle.lower(), h.step_angle.upper())};
}

bool SlopeLimits::kept_by(const ControllerTable& table) const {
  const Control<double> s = table.steepest();
  return (!push_off || s.push_off <= *push_off) && (!step_angle || s.step_angle <= *step_angle);
}

}  // namespace ipwalk
