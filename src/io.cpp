#include "ipwalk/io.hpp"
#include "ipwalk/advice.hpp"
#include "ipwalk/version.hpp"
#include "ipwalk/detail/io_text.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <numbers>
#include <set>
#include <sstream>

#include <matio.h>
#include <yaml-cpp/yaml.h>

namespace ipwalk {
namespace detail {

std::string format_double(double x) {
  std::array<char, 32> buf{};
  // Whole numbers as such (1000000000, not 1e+09).
  const bool whole = std::abs(x) < 1e15 && std::floor(x) == x;
  const auto result = whole ? std::to_chars(buf.data(), buf.data() + buf.size(), x, std::chars_format::fixed)
                            : std::to_chars(buf.data(), buf.data() + buf.size(), x);
  return std::string(buf.data(), result.ptr);
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file for reading");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

}  // namespace detail

namespace {

using detail::format_double;
using detail::read_text;

/// A YAML mapping with the keys that were read, to reject unknown ones.
class YamlSection {
 public:
  YamlSection(const YAML::Node& node, std::string source, std::string path)
      : node_(node), source_(std::move(source)), path_(std::move(path)) {
    if (!node_.IsMap()) throw InputError(source_ + ": '" + label() + "' must be a mapping");
    // yaml-cpp keeps every duplicate and node_[key] finds the first: refuse them.
    std::set<std::string> keys;
    for (const auto& entry : node_) {
      if (!entry.first.IsScalar()) throw InputError(source_ + ": a key of '" + label() + "' is not a string");
      const std::string key = entry.first.Scalar();
      if (!keys.insert(key).second) throw InputError(source_ + ": duplicate key '" + qualified(key) + "'");
    }
  }

  /// Whether the section holds `key` (an optional key: named in a typo's suggestion either way).
  bool has(const std::string& key) {
    known_.insert(key);
    return static_cast<bool>(node_[key]);
  }

  YamlSection section(const std::string& key) {
    seen_.insert(key);
    if (!node_[key]) throw missing(key);
    return YamlSection(node_[key], source_, qualified(key));
  }

  double number(const std::string& key) {
    seen_.insert(key);
    const YAML::Node value = node_[key];
    if (!value) throw missing(key);
    return to_number(value, qualified(key));
  }

  double number_or(const std::string& key, double fallback) { return has(key) ? number(key) : fallback; }

  int integer_or(const std::string& key, int fallback) {
    if (!has(key)) return fallback;
    const double x = number(key);
    if (!(std::floor(x) == x) || std::abs(x) > 1e9) {
      throw InputError(source_ + ": key '" + qualified(key) + "' must be a whole number, got " + format_double(x));
    }
    return static_cast<int>(x);
  }

  std::string text_or(const std::string& key, const std::string& fallback) {
    if (!has(key)) return fallback;
    seen_.insert(key);
    if (!node_[key].IsScalar()) throw InputError(source_ + ": key '" + qualified(key) + "' must be a string");
    return node_[key].Scalar();
  }

  std::vector<double> numbers(const std::string& key) {
    seen_.insert(key);
    const YAML::Node value = node_[key];
    if (!value) throw missing(key);
    if (!value.IsSequence()) throw InputError(source_ + ": key '" + qualified(key) + "' must be a list of numbers");
    std::vector<double> out;
    for (std::size_t i = 0; i < value.size(); ++i) {
      out.push_back(to_number(value[i], qualified(key) + "[" + std::to_string(i) + "]"));
    }
    return out;
  }

  /// Throws on any key that was never read (a typo would otherwise be ignored).
  void reject_unknown() const {
    for (const auto& entry : node_) {
      const std::string key = entry.first.Scalar();
      if (seen_.count(key)) continue;
      std::string message = source_ + ": unknown key '" + qualified(key) + "'";
      for (const std::string& other : known_) {
        if (!seen_.count(other) && edit_distance(other, key) <= 2) {
          message += " (did you mean '" + qualified(other) + "'?)";
          break;
        }
      }
      throw InputError(message);
    }
  }

 private:
  /// "missing key", naming a key of the section that looks like a typo of it.
  InputError missing(const std::string& key) const {
    std::string message = source_ + ": missing key '" + qualified(key) + "'";
    for (const auto& entry : node_) {
      const std::string other = entry.first.Scalar();
      if (!seen_.count(other) && edit_distance(other, key) <= 2) {
        message += " (it has the unknown key '" + qualified(other) + "': a typo?)";
        break;
      }
    }
    return InputError(message);
  }
  std::string label() const { return path_.empty() ? "<top level>" : path_; }
  std::string qualified(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }

  double to_number(const YAML::Node& value, const std::string& key) const {
    if (!value.IsScalar()) throw InputError(source_ + ": key '" + key + "' must be a number");
    // A quoted scalar carries the non-specific tag "!": it is a string, not a number.
    if (value.Tag() == "!") {
      throw InputError(source_ + ": key '" + key + "' must be a number, got the string \"" + value.Scalar() + "\"");
    }
    try {
      return value.as<double>();
    } catch (const YAML::Exception&) {
      throw InputError(source_ + ": key '" + key + "' must be a number, got '" + value.Scalar() + "'");
    }
  }

  YAML::Node node_;
  std::string source_;
  std::string path_;
  std::set<std::string> seen_;
  std::set<std::string> known_;  ///< optional keys asked for, present or not
};

void require(bool ok, const std::string& source, const std::string& key, double value, const std::string& rule) {
  if (!ok) throw InputError(source + ": key '" + key + "' = " + format_double(value) + " " + rule);
}

}  // namespace

namespace {

/// Output files are named after the config: letters, digits and . _ + - only,
/// not starting with a dot or dash, at most 64 characters.
bool safe_name(const std::string& name) {
  if (name.empty() || name.size() > 64 || name[0] == '.' || name[0] == '-') return false;
  return std::all_of(name.begin(), name.end(), [](char ch) {
    const auto u = static_cast<unsigned char>(ch);
    return std::isalnum(u) || ch == '.' || ch == '_' || ch == '+' || ch == '-';
  });
}

/// The default name: the file's stem, with anything unsafe replaced by '_'.
std::string name_from_path(const std::string& source) {
  std::string stem = source;
  if (const auto slash = stem.find_last_of('/'); slash != std::string::npos) stem = stem.substr(slash + 1);
  if (const auto dot = stem.find_last_of('.'); dot != std::string::npos && dot > 0) stem = stem.substr(0, dot);
  if (stem.size() > 64) stem.resize(64);
  for (char& ch : stem) {
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '.' && ch != '_' && ch != '+' && ch != '-') ch = '_';
  }
  if (stem.empty() || stem[0] == '.' || stem[0] == '-') stem = "config" + stem;
  return stem.substr(0, 64);
}

}  // namespace

void validate(const Config& c, const std::string& source) {
  if (!safe_name(c.name)) {
    std::string shown = c.name.substr(0, 80);
    for (char& ch : shown) ch = std::isprint(static_cast<unsigned char>(ch)) ? ch : '?';
    throw InputError(source + ": key 'name' = '" + shown +
                     "' must be 1-64 letters, digits, '.', '_', '+' or '-', not starting with '.' or '-' (it names output files)");
  }
  // SI magnitudes a walker can have; outside them the margins overflow to
  // -inf or lose every digit (mass 4.9e-324, gravity 1e308).
  constexpr double kSmallest = 1e-6, kLargest = 1e6;
  const auto physical = [&](const std::string& key, double v) {
    require(std::isfinite(v) && v >= kSmallest && v <= kLargest, source, key, v,
            "must be finite and positive, within [1e-06, 1e+06] (SI units; outside it the model's margins overflow)");
  };
  const auto non_negative = [&](const std::string& key, double v) {
    require(std::isfinite(v) && v >= 0.0, source, key, v, "must be finite and non-negative");
  };
  physical("walker.mass", c.walker.mass);
  physical("walker.gravity", c.walker.gravity);
  physical("walker.leg_length", c.walker.leg_length);
  physical("limits.push_off_max", c.limits.push_off_max);
  physical("limits.step_angle_max", c.limits.step_angle_max);
  require(c.limits.step_angle_max < std::numbers::pi / 4, source, "limits.step_angle_max", c.limits.step_angle_max,
          "must be below 45 deg (0.7853981634 rad): the model needs cos(2 phi) > 0");
  physical("limits.speed_max", c.limits.speed_max);
  non_negative("disturbance.leg_length", c.disturbance.leg_length);
  non_negative("disturbance.push_off", c.disturbance.push_off);
  non_negative("disturbance.step_angle", c.disturbance.step_angle);
  non_negative("disturbance.speed", c.disturbance.speed);
  require(c.disturbance.leg_length < c.walker.leg_length, source, "disturbance.leg_length", c.disturbance.leg_length,
          "must be smaller than walker.leg_length");
  // An error wider than the range it perturbs means nothing physical.
  require(c.disturbance.push_off <= c.limits.push_off_max, source, "disturbance.push_off", c.disturbance.push_off,
          "must not exceed limits.push_off_max = " + format_double(c.limits.push_off_max));
  require(c.disturbance.step_angle <= c.limits.step_angle_max, source, "disturbance.step_angle",
          c.disturbance.step_angle, "must not exceed limits.step_angle_max = " + format_double(c.limits.step_angle_max));
  require(c.disturbance.speed <= c.limits.speed_max, source, "disturbance.speed", c.disturbance.speed,
          "must not exceed limits.speed_max = " + format_double(c.limits.speed_max));
  require(c.limits.step_angle_max + c.disturbance.step_angle < std::numbers::pi / 4, source, "disturbance.step_angle",
          c.disturbance.step_angle,
          "plus limits.step_angle_max = " + format_double(c.limits.step_angle_max) +
              " must be below 45 deg (0.7853981634 rad): every applied angle needs cos(2 phi) > 0");
  if (c.targets.empty()) throw InputError(source + ": key 'targets' must list at least one target speed");
  for (std::size_t i = 0; i < c.targets.size(); ++i) {
    const std::string key = "targets[" + std::to_string(i) + "]";
    require(std::isfinite(c.targets[i]) && c.targets[i] >= 0.0 && c.targets[i] <= c.limits.speed_max, source, key,
            c.targets[i], "must lie in [0, limits.speed_max = " + format_double(c.limits.speed_max) + "]");
  }
  if (c.targets.size() > kMaxTargets) {
    throw InputError(source + ": key 'targets' lists " + std::to_string(c.targets.size()) + " speeds, at most " +
                     std::to_string(kMaxTargets) + " are allowed");
  }
  require(c.table_points >= 2 && c.table_points <= kMaxTablePoints, source, "table_points", c.table_points,
          "must lie in [2, " + std::to_string(kMaxTablePoints) + "]");
  require(c.verify_cells >= 1 && c.verify_cells <= kMaxCells, source, "verify.cells", c.verify_cells,
          "must lie in [1, " + std::to_string(kMaxCells) + "]");
  require(c.engine.step_angle_steps >= 8 && c.engine.step_angle_steps <= 4096, source, "engine.step_angle_steps",
          c.engine.step_angle_steps, "must lie in [8, 4096]");
  require(c.engine.measured_pieces >= 1 && c.engine.measured_pieces <= 256, source, "engine.measured_pieces",
          c.engine.measured_pieces, "must lie in [1, 256]");
  require(c.engine.max_nodes >= 4 && c.engine.max_nodes <= kMaxTableNodes, source, "engine.max_nodes",
          c.engine.max_nodes, "must lie in [4, " + std::to_string(kMaxTableNodes) + "]");
}

Config parse_config(const std::string& yaml_text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw InputError(source + ": malformed YAML: " + e.what());
  }
  if (!root || root.IsNull()) throw InputError(source + ": empty parameter file");
  YamlSection top(root, source, "");
  Config c;
  c.name = top.text_or("name", name_from_path(source));

  YamlSection walker = top.section("walker");
  c.walker.mass = walker.number("mass");
  c.walker.gravity = walker.number("gravity");
  c.walker.leg_length = walker.number("leg_length");
  walker.reject_unknown();

  YamlSection limits = top.section("limits");
  c.limits.push_off_max = limits.number("push_off_max");
  c.limits.step_angle_max = limits.number("step_angle_max");
  c.limits.speed_max = limits.number("speed_max");
  limits.reject_unknown();

  YamlSection disturbance = top.section("disturbance");
  c.disturbance.leg_length = disturbance.number("leg_length");
  c.disturbance.push_off = disturbance.number("push_off");
  c.disturbance.step_angle = disturbance.number("step_angle");
  c.disturbance.speed = disturbance.number("speed");
  disturbance.reject_unknown();

  c.targets = top.numbers("targets");
  c.table_points = top.integer_or("table_points", c.table_points);
  if (top.has("verify")) {
    YamlSection verify = top.section("verify");
    c.verify_cells = verify.integer_or("cells", c.verify_cells);
    verify.reject_unknown();
  }
  if (top.has("engine")) {
    YamlSection engine = top.section("engine");
    c.engine.step_angle_steps = engine.integer_or("step_angle_steps", c.engine.step_angle_steps);
    c.engine.measured_pieces = engine.integer_or("measured_pieces", c.engine.measured_pieces);
    c.engine.max_nodes = engine.integer_or("max_nodes", c.engine.max_nodes);
    engine.reject_unknown();
  }
  top.reject_unknown();
  validate(c, source);
  return c;
}

Config load_config(const std::string& path) { return parse_config(read_text(path), path); }

namespace {

/// Text for an error message: non-printable bytes as \xNN (a BOM or a
/// control character would otherwise be invisible), cut to 40 characters.
std::string printable(const std::string& text) {
  std::string out;
  for (std::size_t i = 0; i < text.size() && i < 40; ++i) {
    const auto u = static_cast<unsigned char>(text[i]);
    if (std::isprint(u)) {
      out += text[i];
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02X", u);
      out += buf;
    }
  }
  return text.size() > 40 ? out + "..." : out;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  const auto e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

/// A decimal number (std::from_chars: locale-independent, no hex floats),
/// with an optional leading '+'.
double csv_number(const std::string& field, const std::string& where) {
  const char* first = field.data();
  const char* last = field.data() + field.size();
  if (first != last && *first == '+' && last - first > 1 && (std::isdigit(static_cast<unsigned char>(first[1])) || first[1] == '.')) ++first;
  double value = 0.0;
  const auto [end, error] = std::from_chars(first, last, value, std::chars_format::general);
  if (field.empty() || end != last || error == std::errc::invalid_argument) {
    throw InputError(where + ": not a number: '" + printable(field) + "'");
  }
  if (error == std::errc::result_out_of_range) throw InputError(where + ": '" + printable(field) + "' is out of range");
  return value;
}

/// The fields of one data line: exactly 3, none empty.
std::array<double, 3> csv_row(const std::string& line, const std::string& where) {
  static constexpr std::array<const char*, 3> kNames = {"omega", "p", "phi"};
  std::vector<std::string> fields;
  for (std::size_t start = 0;;) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(trim(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (fields.size() != 3) {
    throw InputError(where + ": expected 3 columns (omega,p,phi), got " + std::to_string(fields.size()) + ": '" +
                     printable(line) + "'");
  }
  std::array<double, 3> row{};
  for (std::size_t c = 0; c < 3; ++c) row[c] = csv_number(fields[c], where + ", column '" + kNames[c] + "'");
  return row;
}

}  // namespace

ControllerTable table_from_csv(const std::string& text_in, const std::string& source) {
  // A UTF-8 byte-order mark (spreadsheet exports) is not part of the header.
  const std::string bom = "\xEF\xBB\xBF";
  const std::string text = text_in.compare(0, bom.size(), bom) == 0 ? text_in.substr(bom.size()) : text_in;
  std::istringstream in(text);
  std::string line;
  std::size_t line_number = 0;
  bool header_seen = false;
  std::vector<double> speeds, push_off, step_angle;
  std::vector<std::size_t> lines;
  while (std::getline(in, line)) {
    ++line_number;
    line = trim(line);
    if (line.empty() || line[0] == '#') continue;
    const std::string where = source + ": line " + std::to_string(line_number);
    if (!header_seen) {
      std::string header;
      for (char ch : line) if (ch != ' ' && ch != '\t') header += ch;
      if (header != "omega,p,phi") throw InputError(where + ": expected the header 'omega,p,phi', got '" + printable(line) + "'");
      header_seen = true;
      continue;
    }
    if (speeds.size() >= kMaxTableRows) {
      throw InputError(where + ": more than " + std::to_string(kMaxTableRows) + " rows");
    }
    const std::array<double, 3> row = csv_row(line, where);
    speeds.push_back(row[0]);
    push_off.push_back(row[1]);
    step_angle.push_back(row[2]);
    lines.push_back(line_number);
  }
  if (!header_seen) throw InputError(source + ": empty table (expected the header 'omega,p,phi')");
  return ControllerTable(std::move(speeds), std::move(push_off), std::move(step_angle), source, std::move(lines));
}

std::string table_to_csv(const ControllerTable& table) {
  std::ostringstream out;
  out << std::setprecision(17) << "omega,p,phi\n";
  for (std::size_t k = 0; k < table.size(); ++k) {
    out << table.speeds()[k] << ',' << table.push_off()[k] << ',' << table.step_angle()[k] << '\n';
  }
  return out.str();
}

namespace {

/// A JSON value for an error message, bounded: scalars as written (cut to 40
/// characters), arrays and objects by their type (dump() of a deeply nested
/// value would recurse without bound).
}  // namespace

std::string json_value_text(const nlohmann::json& v) {
  if (v.is_structured()) return std::string("an ") + v.type_name();
  std::string text = v.dump();
  if (text.size() > 40) text = text.substr(0, 40) + "...";
  return text;
}

std::vector<double> json_numbers(const nlohmann::json& a, const std::string& key, const std::string& source) {
  if (!a.is_array()) throw InputError(source + ": key '" + key + "' must be an array of numbers, got " + json_value_text(a));
  if (a.size() > kMaxTableRows) {
    throw InputError(source + ": key '" + key + "' has " + std::to_string(a.size()) + " rows, at most " +
                     std::to_string(kMaxTableRows) + " are allowed");
  }
  std::vector<double> out;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_number()) {
      throw InputError(source + ": key '" + key + "[" + std::to_string(i) + "]' must be a number, got " +
                       json_value_text(a[i]));
    }
    out.push_back(a[i].get<double>());
  }
  return out;
}

namespace {

/// The keys of design's <name>.json besides the table (docs/model.md; design.cpp), its self-description included.
const std::set<std::string> kExportKeys = {"name",     "target",   "config",         "certificate", "design",
                                           "note",     "format",   "format_version", "ipwalk_version",
                                           "units",    "config_file", "settings",    "reproduce",
                                           "steady_speed", "float_header", "safe_scale", "fall_free_scale", "steepest_slope"};

void reject_unknown_keys(const nlohmann::json& t, bool top_level, const std::string& source) {
  for (const auto& [key, value] : t.items()) {
    if (key == "omega" || key == "p" || key == "phi" || (top_level && kExportKeys.count(key))) continue;
    throw InputError(source + ": unknown key '" + (top_level ? "" : "table.") + key + "' in the table");
  }
}

}  // namespace

ControllerTable table_from_json(const nlohmann::json& j, const std::string& source) {
  const bool wrapped = j.is_object() && !j.contains("omega") && j.contains("table");
  const nlohmann::json& t = wrapped ? j.at("table") : j;
  if (!t.is_object()) throw InputError(source + ": a JSON table must be an object with arrays 'omega', 'p', 'phi'");
  reject_unknown_keys(t, !wrapped, source);
  const auto column = [&](const char* key) {
    if (!t.contains(key)) throw InputError(source + ": missing key '" + key + "'");
    return json_numbers(t.at(key), key, source);
  };
  return ControllerTable(column("omega"), column("p"), column("phi"), source);
}

nlohmann::json parse_json(const std::string& text, const std::string& source) {
  // Duplicate keys: nlohmann keeps the last one silently; one key set per open object.
  std::vector<std::set<std::string>> open;
  std::string duplicate;
  const nlohmann::json::parser_callback_t check = [&](int, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
    using E = nlohmann::json::parse_event_t;
    if (event == E::object_start) open.emplace_back();
    if (event == E::object_end && !open.empty()) open.pop_back();
    if (event == E::key && !open.empty() && !open.back().insert(parsed.get<std::string>()).second && duplicate.empty()) {
      duplicate = parsed.get<std::string>();
    }
    return true;
  };
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text, check);
  } catch (const nlohmann::json::exception& e) {  // parse errors and out-of-range numbers (1e400)
    throw InputError(source + ": malformed JSON: " + e.what());
  }
  if (!duplicate.empty()) throw InputError(source + ": duplicate key '" + duplicate.substr(0, 80) + "'");
  return j;
}

ControllerTable table_from_json_text(const std::string& text, const std::string& source) {
  return table_from_json(parse_json(text, source), source);
}

nlohmann::json table_to_json(const ControllerTable& table) {
  return {{"omega", table.speeds()}, {"p", table.push_off()}, {"phi", table.step_angle()}};
}


std::optional<double> parse_finite(const std::string& text) {
  std::size_t used = 0;
  double x = 0.0;
  try {
    x = std::stod(text, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (text.empty() || used != text.size() || !std::isfinite(x)) return std::nullopt;
  return x;
}

std::vector<double> LinearRange::values() const {
  std::vector<double> out;
  const int n = static_cast<int>(count);
  for (int k = 0; k < n; ++k) out.push_back(k + 1 == n ? hi : lo + (hi - lo) * k / (n - 1));
  return out;
}

std::optional<LinearRange> parse_linear_range(const std::string& text) {
  const std::size_t a = text.find(':'), b = a == std::string::npos ? a : text.find(':', a + 1);
  if (b == std::string::npos || text.find(':', b + 1) != std::string::npos) return std::nullopt;
  const std::optional<double> lo = parse_finite(text.substr(0, a)), hi = parse_finite(text.substr(a + 1, b - a - 1)),
                              n = parse_finite(text.substr(b + 1));
  if (!lo || !hi || !n) return std::nullopt;
  return LinearRange{*lo, *hi, *n};
}

ControllerTable read_table(const std::string& path, std::optional<double> target) {
  if (path.ends_with(".mat")) return mat_table(read_mat(path), target, path);
  if (path.ends_with(".json")) return table_from_json_text(read_text(path), path);
  if (path.ends_with(".csv")) return table_from_csv(read_text(path), path);
  throw InputError(path + ": unknown table format (expected .csv, .json or .mat)");
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw InputError(path + ": cannot open file for writing");
  out << text;
  if (!out) throw InputError(path + ": writing failed");
}

std::string c_initializer(const std::vector<double>& values, const std::string& indent, Arithmetic arithmetic) {
  const bool single = arithmetic == Arithmetic::binary32;
  std::ostringstream out;
  out << std::setprecision(single ? 9 : 17) << "{";
  for (std::size_t i = 0; i < values.size(); ++i) {
    out << (i % 4 == 0 ? "\n    " + indent : " ");
    if (single) {
      // A float literal: a decimal point or exponent, and the suffix.
      std::ostringstream v;
      v << std::setprecision(9) << static_cast<float>(values[i]);
      std::string text = v.str();
      if (text.find_first_of(".e") == std::string::npos) text += ".0";
      out << text << "f";
    } else {
      out << values[i];
    }
    out << (i + 1 < values.size() ? "," : "");
  }
  out << "\n" << indent << "}";
  return out.str();
}

std::string c_control_function(const std::string& function, const std::string& params, const std::string& speeds,
                               const std::string& push_off, const std::string& step_angle, const std::string& nodes,
                               Arithmetic arithmetic) {
  const std::string type = arithmetic == Arithmetic::binary32 ? "float" : "double";
  std::ostringstream out;
  const auto set = [&](const std::string& k) {
    return "    *push_off = " + push_off + "[" + k + "];\n    *step_angle = " + step_angle + "[" + k + "];\n    return;\n";
  };
  out << "static inline void " << function << "(" << params << type << " measured, " << type << "* push_off, " << type
      << "* step_angle) {\n"
      << "  const int n = " << nodes << ";\n"
      << "  int k = 0;\n"
      << "  " << type << " t;\n"
      << "  if (!(measured > " << speeds << "[0])) {\n" << set("0") << "  }\n"
      << "  if (!(measured < " << speeds << "[n - 1])) {\n" << set("n - 1") << "  }\n"
      << "  while (k + 2 < n && " << speeds << "[k + 1] <= measured) ++k;\n"
      << "  t = (measured - " << speeds << "[k]) / (" << speeds << "[k + 1] - " << speeds << "[k]);\n"
      << "  *push_off = " << push_off << "[k] + (" << push_off << "[k + 1] - " << push_off << "[k]) * t;\n"
      << "  *step_angle = " << step_angle << "[k] + (" << step_angle << "[k + 1] - " << step_angle << "[k]) * t;\n"
      << "}\n";
  return out.str();
}

std::string table_to_c_header(const ControllerTable& table, const std::string& symbol, const std::string& comment,
                              const std::vector<std::pair<std::string, std::string>>& defines) {
  const Arithmetic arithmetic = table.arithmetic();
  const std::string type = arithmetic == Arithmetic::binary32 ? "float" : "double";
  std::string guard = symbol;
  for (char& ch : guard) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  std::ostringstream out;
  out << std::setprecision(17);
  out << "/* " << comment << "\n * Generated by ipwalk. Dependency-free C99.\n"
      << " * " << symbol << "_control(measured_speed [rad/s], &push_off [kg m/s], &step_angle [rad]):\n"
      << " * linear interpolation, clamped to the end values outside the table, every operation in " << type
      << "\n * (IEEE 754 " << (arithmetic == Arithmetic::binary32 ? "binary32" : "binary64")
      << ", round to nearest). The certificate covers this evaluation: the node values as written,\n"
      << " * the interpolation's rounding bounded by " << guard
      << "_ROUNDING_BOUND (units of the larger node, whatever the\n"
      << " * order of evaluation, FMA contraction (-ffp-contract=fast) or wider intermediates (x87))"
      << (arithmetic == Arithmetic::binary32 ? ",\n * and the rounding of the measured speed to float (folded into the speed error)" : "")
      << ".\n * It assumes no -ffast-math / -funsafe-math-optimizations (which may reorder or flush to zero). */\n"
      << "#ifndef " << guard << "_H\n#define " << guard << "_H\n\n";
  const auto array = [&](const char* suffix, const std::vector<double>& v) {
    out << "static const " << type << " " << symbol << "_" << suffix << "[" << v.size()
        << "] = " << c_initializer(v, "", arithmetic) << ";\n";
  };
  out << "#define " << guard << "_NODES " << table.size() << "\n";
  out << "#define " << guard << "_ARITHMETIC \"" << type << "\"\n";
  out << "#define " << guard << "_ROUNDING_BOUND " << interpolation_rounding(1.0, arithmetic)
      << " /* |computed - exact| <= this * max |node value| of the segment (+ underflow) */\n";
  for (const auto& [name, value] : defines) out << "#define " << guard << "_" << name << " " << value << "\n";
  array("speed", table.speeds());
  array("push_off", table.push_off());
  array("step_angle", table.step_angle());
  out << "\n"
      << c_control_function(symbol + "_control", "", symbol + "_speed", symbol + "_push_off", symbol + "_step_angle",
                            guard + "_NODES", arithmetic)
      << "\n"
      << "#endif\n";
  return out.str();
}

nlohmann::json to_json(const Disturbance& d) {
  // The parameter file's own key names.
  return {{"leg_length", d.leg_length}, {"push_off", d.push_off}, {"step_angle", d.step_angle}, {"speed", d.speed}};
}

nlohmann::json export_header(const std::string& format) {
  return {{"format", format},
          {"format_version", 1},
          {"ipwalk_version", version},
          {"units",
           {{"speed", "rad/s (stance-leg angular speed at mid-stance)"},
            {"push_off", "kg m/s"},
            {"step_angle", "rad"},
            {"leg_length", "m"},
            {"mass", "kg"},
            {"gravity", "m/s^2"},
            {"steps", "walking steps, mid-stance to mid-stance (worst-case or expected as each field says)"},
            {"seconds", "s (wall clock)"}}}};
}

nlohmann::json to_json(const Config& c) {
  return {{"name", c.name},
          {"walker", {{"mass", c.walker.mass}, {"gravity", c.walker.gravity}, {"leg_length", c.walker.leg_length}}},
          {"limits",
           {{"push_off_max", c.limits.push_off_max},
            {"step_angle_max", c.limits.step_angle_max},
            {"speed_max", c.limits.speed_max}}},
          {"disturbance", to_json(c.disturbance)},
          {"targets", c.targets},
          {"table_points", c.table_points},
          {"verify", {{"cells", c.verify_cells}}},
          {"engine",
           {{"step_angle_steps", c.engine.step_angle_steps},
            {"measured_pieces", c.engine.measured_pieces},
            {"max_nodes", c.engine.max_nodes}}}};
}

}  // namespace ipwalk
