// The ipwalk command-line tool: the only place that reads files, prints and
// exits. Every subcommand maps to one library call.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <unistd.h>

#include "ipwalk/advice.hpp"
#include "ipwalk/compare.hpp"
#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/design.hpp"
#include "ipwalk/family.hpp"
#include "ipwalk/nlp.hpp"
#include "ipwalk/io.hpp"
#include "ipwalk/limits.hpp"
#include "ipwalk/markov.hpp"
#include "ipwalk/robustness.hpp"
#include "ipwalk/simulate.hpp"
#include "ipwalk/verify.hpp"
#include "ipwalk/version.hpp"
#include "plot_command.hpp"
#include "terminal_progress.hpp"

namespace {

using namespace ipwalk;

std::string fixed(double x, int digits = 3) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, x);
  return buf;
}

std::string range_text(const std::optional<Range>& r) {
  if (!r) return "none";
  return "[" + fixed((*r)[0]) + ", " + fixed((*r)[1]) + "] (width " + fixed((*r)[1] - (*r)[0]) + ")";
}

void write_json(const std::string& path, const nlohmann::json& j) { write_text(path, j.dump(2) + "\n"); }

/// A self-describing export: format, versions and units first, then the
/// config as values, the command's settings, and the command's own fields.
nlohmann::json exported(const std::string& format, const Config& config, const std::string& config_path,
                        const nlohmann::json& settings, const nlohmann::json& body) {
  nlohmann::json j = export_header(format);
  j.update(body);
  j["config"] = to_json(config);
  j["config_file"] = config_path;
  j["settings"] = settings;
  return j;
}

void print_verify(const std::string& label, const VerifyReport& r, std::ostream& out) {
  const Disturbance& d = r.disturbance;
  out << "verify " << label << ", target " << fixed(r.target) << " rad/s\n"
      << "  " << r.cells.size() << " true-speed cells; D: dl " << fixed(d.leg_length, 4) << " m, dp "
      << fixed(d.push_off, 4) << " kg m/s, dphi " << fixed(d.step_angle, 4) << " rad, dw " << fixed(d.speed, 4)
      << " rad/s\n"
      << "  proved fall-free " << fixed(100 * r.safe_fraction, 1) << " %, refuted " << fixed(100 * r.fails_fraction, 1)
      << " %, unknown " << fixed(100 * r.unknown_fraction, 1) << " % of the speed range\n";
  // Where the proof fails, as speed ranges (the first few).
  std::vector<Range> refuted, unknown;
  for (const CellResult& c : r.cells) {
    std::vector<Range>* runs = c.status == CellStatus::fails ? &refuted : c.status == CellStatus::unknown ? &unknown : nullptr;
    if (!runs) continue;
    if (!runs->empty() && runs->back()[1] == c.lo) runs->back()[1] = c.hi;
    else runs->push_back({c.lo, c.hi});
  }
  for (const auto& [what, runs] : {std::pair<const char*, const std::vector<Range>*>{"refuted on", &refuted},
                                    {"unproved on", &unknown}}) {
    if (runs->empty()) continue;
    out << "  " << what;
    for (std::size_t i = 0; i < std::min<std::size_t>(runs->size(), 5); ++i)
      out << " [" << fixed((*runs)[i][0]) << ", " << fixed((*runs)[i][1]) << "]";
    if (runs->size() > 5) out << " and " << runs->size() - 5 << " more ranges";
    out << " rad/s\n";
  }
  out << "  viable set:";
  if (r.viable_set.empty()) out << " empty";
  for (const auto& v : r.viable_set) out << " [" << fixed(v[0]) << ", " << fixed(v[1]) << "]";
  out << "\n  goal set: " << range_text(r.goal_set) << "\n  worst-case steps to the goal set: "
      << (r.max_steps_to_goal ? std::to_string(*r.max_steps_to_goal) : std::string("none (some speeds never arrive)"))
      << "\n  paper's notion (eq. 17): Lyapunov decrease proved everywhere outside " << range_text(r.lyapunov_goal_set)
      << "\n";
  // Three of them (neighbouring cells can share one: each is shown once).
  std::vector<std::string> shown;
  std::size_t used = 0;
  for (; used < r.counterexamples.size() && shown.size() < 3; ++used) {
    const Counterexample& c = r.counterexamples[used];
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "  counterexample: omega %.6f, measured %.6f, applied p %.6f, phi %.6f, l %.6f -> %s (margin %.3g)\n",
                  c.speed, c.speed_measured, c.push_off, c.step_angle, c.leg_length,
                  std::string(to_string(c.mode)).c_str(), c.margin);
    if (std::find(shown.begin(), shown.end(), buf) == shown.end()) shown.emplace_back(buf);
  }
  for (const std::string& line : shown) out << line;
  if (r.counterexamples.size() > used) out << "  ... " << r.counterexamples.size() - used << " more counterexamples\n";
  if (r.timed_out) out << "  TIME LIMIT reached: the cells not analysed in time are unknown\n";
  out << "  " << (r.certified ? "CERTIFIED: fall-free and viable over all of [0, speed_max]" : "NOT CERTIFIED") << " ("
      << fixed(r.seconds, 3) << " s)\n";
}

void print_simulation(const std::string& label, const SimulationReport& s, std::ostream& out) {
  out << "simulate " << label << ": " << s.runs << " runs, " << s.steps << " steps, " << s.falls << " falls";
  if (s.falls > 0) {
    out << " (";
    for (FailureMode m : kFailureModes) out << to_string(m) << " " << s.falls_by_mode[static_cast<std::size_t>(m)] << " ";
    out << ")";
  }
  out << "\n  final speed over surviving runs: "
      << (s.final_speed ? "[" + fixed((*s.final_speed)[0]) + ", " + fixed((*s.final_speed)[1]) + "]" : std::string("none"))
      << " rad/s; " << fixed(s.seconds, 3) << " s, " << fixed(s.steps_per_second / 1e6, 1) << " M steps/s\n";
}

std::string steps_text(std::optional<int> steps) { return steps ? std::to_string(*steps) : std::string("-"); }

/// A proved lower bound, "-" if none, marked "*" where the time limit stopped
/// its search early (still proved, but weaker).
std::string bound_text(const std::optional<GoalBound>& b) {
  return b ? fixed(b->bound) + (b->timed_out ? "*" : "") : std::string("-");
}

/// "x / bound" to two digits, "-" without a positive bound.
std::string ratio_text(std::optional<double> x, const std::optional<GoalBound>& b) {
  return x && b && b->bound > 0.0 ? fixed(*x / b->bound, 2) : std::string("-");
}

/// The certified points of a front without the dominated ones (another
/// point has at most as many worst-case steps and a goal no larger).
std::vector<std::pair<int, double>> certified_front(const DesignedController& c, GoalMeasure measure) {
  std::vector<std::pair<int, double>> points;
  for (const FrontPoint& p : c.front) {
    if (p.certified && p.certified_max_steps) {
      points.emplace_back(*p.certified_max_steps, measure_of(*p.certified_goal_set, c.target, measure));
    }
  }
  std::sort(points.begin(), points.end());
  std::vector<std::pair<int, double>> kept;
  // Sorted by steps, then size: a point is kept if it is smaller than every one before it.
  for (const auto& p : points) {
    if (kept.empty() || p.second < kept.back().second) kept.push_back(p);
  }
  return kept;
}

/// The stronger of a controller's two proved radius bounds (any steps, and
/// within its own worst-case steps).
std::optional<GoalBound> best_radius_bound(const DesignedController& c) {
  std::optional<GoalBound> b = c.radius_bound;
  if (c.steps_radius_bound && (!b || c.steps_radius_bound->goal.bound > b->bound)) b = c.steps_radius_bound->goal;
  return b;
}

/// A scale of D: two decimals, more where they would hide it (1.0001).
std::string scale_text(double scale) {
  if (std::abs(100.0 * scale - std::round(100.0 * scale)) < 1e-6) return fixed(scale, 2);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", scale);
  return buf;
}

/// A proved scale (a bisection's lower end), rounded down to what is shown:
/// the asked scale itself where it is that (1.0001), else two decimals.
std::string proved_scale_text(double scale) {
  const double shown = std::floor(100.0 * scale + 1e-9) / 100.0;
  return scale - shown < 1e-9 || scale < 1.01 ? scale_text(scale) : fixed(shown, 2);
}

void print_design(const DesignReport& report, GoalMeasure measure, std::ostream& out) {
  out << "| controller | target (rad/s) | certified | goal set (rad/s) | radius | proved radius >= | within its steps >= | "
         "ratio | width | steady speed (Monte Carlo), mean [5-95 %] | safe scale | fall-free up to | worst-case steps | nodes | seconds |\n"
      << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const DesignedController& c : report.controllers) {
    const VerifyReport& r = c.certificate;
    const bool goal = c.table && r.goal_set;
    const double radius = goal ? measure_of(*r.goal_set, c.target, GoalMeasure::radius) : 0.0;
    const auto value = [&](double x) { return goal ? fixed(x) : std::string("-"); };
    const std::string steady = c.steady && c.steady->samples > 0
                                   ? fixed(c.steady->mean) + " [" + fixed(c.steady->p05) + ", " + fixed(c.steady->p95) + "]"
                                   : std::string("-");
    out << "| " << c.name << " | " << fixed(c.target) << " | " << (c.certified() ? "yes" : "NO") << " | "
        << (goal ? "[" + fixed((*r.goal_set)[0]) + ", " + fixed((*r.goal_set)[1]) + "]" : std::string("none")) << " | "
        << value(radius) << " | " << bound_text(c.radius_bound) << " | "
        << (c.steps_radius_bound ? bound_text(c.steps_radius_bound->goal) : std::string("-")) << " | "
        << (goal ? ratio_text(radius, best_radius_bound(c)) : std::string("-")) << " | "
        << value(goal ? (*r.goal_set)[1] - (*r.goal_set)[0] : 0.0) << " | " << steady << " | "
        << (c.table ? scale_text(c.safe_scale) : std::string("-")) << " | "
        << (c.fall_free_scale ? proved_scale_text(*c.fall_free_scale) + " x D" : std::string("-")) << " | "
        << (c.table ? steps_text(r.max_steps_to_goal) : std::string("-")) << " | "
        << (c.table ? std::to_string(c.table->size()) : std::string("-")) << " | " << fixed(c.seconds, 3) << " |\n";
  }
  out << "total " << fixed(report.seconds, 3) << " s\n";
  const std::string size = measure == GoalMeasure::radius ? "goal radius" : "goal width";
  for (const DesignedController& c : report.controllers) {
    out << c.name << " front (design engine; worst-case steps: " << size << "):";
    for (const FrontPoint& p : c.front) out << "  " << p.max_steps << ": " << fixed(measure_of(p.goal_set, c.target, measure));
    out << "\n";
    const std::vector<std::pair<int, double>> certified = certified_front(c, measure);
    if (certified.empty()) continue;
    out << c.name << " front, certified (worst-case steps: " << size << "):";
    for (const auto& [steps, x] : certified) out << "  " << steps << ": " << fixed(x);
    out << "\n";
  }
  for (const DesignedController& c : report.controllers) {
    if (!c.steps_bound || !c.certificate.goal_set) continue;
    const double width = (*c.certificate.goal_set)[1] - (*c.certificate.goal_set)[0], bound = c.steps_bound->goal.bound;
    out << c.name << ": no static feedback gets every speed into a goal set narrower than " << fixed(bound)
        << (c.steps_bound->goal.timed_out ? "*" : "") << " within " << c.steps_bound->steps
        << " worst-case steps (proved"
        << (c.steps_bound->goal.timed_out ? ", stopped by the time limit"
            : c.steps_bound->from_reach    ? ""
                                           : ": the invariant bound")
        << "); this one is "
        << (bound > 0.0 ? fixed(width / bound, 2) + "x that" : std::string("-")) << "\n";
  }
  for (const DesignedController& c : report.controllers) {
    if (!c.float_certificate) continue;
    const VerifyReport& f = *c.float_certificate;
    out << c.name << " float header: " << (f.certified && f.max_steps_to_goal ? "certified" : "NOT certified")
        << " in binary32, goal set " << range_text(f.goal_set) << ", worst-case steps " << steps_text(f.max_steps_to_goal)
        << "\n";
  }
  for (const DesignedController& c : report.controllers) {
    if (!c.note.empty()) out << "WARNING: " << c.name << ": " << c.note << "\n";
  }
  if (std::any_of(report.controllers.begin(), report.controllers.end(),
                  [](const DesignedController& c) { return c.width_bound && c.width_bound->timed_out; })) {
    out << "* the time limit stopped this proof early: still a proved bound, but weaker\n";
  }
}

void print_limits(const LimitsReport& report, std::ostream& out) {
  out << "| target (rad/s) | proved width >= | certified width <= | ratio | proved radius >= | certified radius <= | "
         "ratio | narrowest certified goal set | seconds |\n"
      << "|---|---|---|---|---|---|---|---|---|\n";
  // Missing values print as "-" (a bound not proved, no controller certified).
  const auto text = [](double x) { return x >= 0.0 ? fixed(x) : std::string("-"); };
  const auto ratio = [](double lo, double hi) { return lo > 0.0 && hi >= 0.0 ? fixed(hi / lo, 3) : std::string("-"); };
  for (const TargetLimits& t : report.targets) {
    const double wl = t.width_bound ? t.width_bound->bound : -1.0, rl = t.radius_bound ? t.radius_bound->bound : -1.0;
    const double wu = t.width_upper().value_or(-1.0), ru = t.radius_upper().value_or(-1.0);
    const bool goal = t.narrowest && t.narrowest->certificate.goal_set;
    out << "| " << fixed(t.target) << " | " << bound_text(t.width_bound) << " | " << text(wu) << " | "
        << ratio(wl, wu) << " | " << bound_text(t.radius_bound) << " | " << text(ru) << " | " << ratio(rl, ru) << " | "
        << (goal ? "[" + fixed((*t.narrowest->certificate.goal_set)[0]) + ", " +
                       fixed((*t.narrowest->certificate.goal_set)[1]) + "]"
                 : std::string("none"))
        << " | " << fixed(t.seconds, 3) << " |\n";
  }
  const auto steps_line = [&](double target, const StepsBound& b, const char* size) {
    out << "target " << fixed(target) << ", entered from all of [0, speed_max] within " << b.steps
        << " worst-case steps: proved " << size << " >= " << fixed(b.goal.bound) << (b.goal.timed_out ? "*" : "")
        << (b.goal.timed_out ? " (stopped by the time limit: proved, but weaker)"
            : b.from_reach    ? " (the reach proof)"
                              : " (the invariant bound: the reach proof adds nothing)")
        << ", " << fixed(b.goal.seconds, 1) << " s\n";
  };
  for (const TargetLimits& t : report.targets) {
    if (t.steps_bound) steps_line(t.target, *t.steps_bound, "width");
    if (t.steps_radius_bound) steps_line(t.target, *t.steps_radius_bound, "radius");
  }
  out << "total " << fixed(report.seconds, 3) << " s\n";
}

/// Everything the command line sets.
struct Args {
  std::string config_path, table_path, json_path, out_dir, format = "csv", extra_table;
  std::optional<double> target;
  std::optional<int> cells, points;
  std::vector<double> targets;
  std::string max_steps = "3", target_range, objective = "radius", safe_scale = "auto";
  int limit_steps = 0;  ///< limits --steps
  bool verify_float = false;  ///< verify --float
  VerifyOptions verify;
  SimulateOptions simulate;
  DesignOptions design;
  CompareOptions compare;
  NlpOptions nlp;
  MarkovOptions markov;
  std::string bins = "2000", scale = "1", distribution = "paper", transitions = "linear";
  std::vector<std::string> tables;
  std::string scales = "1:3:21", robust_bins = "500", robust_out;
  double time_limit = 0.0;  ///< nlp and robustness: seconds in all (0: none)
  TerminalProgress* terminal = nullptr;  ///< progress on stderr (a terminal only)
  mutable std::map<std::string, nlohmann::json> parsed_json;  ///< each .json file parsed once (json_of)
  mutable std::map<std::string, MatTables> parsed_mat;        ///< each .mat file read once (mat_of)
};

/// Clears the progress line before an answer is printed.
void progress_done(const Args& a) {
  if (a.terminal) a.terminal->clear();
}

/// The JSON of a table or family file, read as strictly as any table
/// (parse_json: malformed text, duplicate keys, out-of-range numbers are bad
/// input); null if the file is not .json. Parsed once per command.
const nlohmann::json& json_of(const Args& a, const std::string& path) {
  if (const auto known = a.parsed_json.find(path); known != a.parsed_json.end()) return known->second;
  nlohmann::json j;
  if (path.ends_with(".json")) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    j = parse_json(text.str(), path);
  }
  return a.parsed_json.emplace(path, std::move(j)).first->second;
}

/// The tables of a .mat file, read once per command.
const MatTables& mat_of(const Args& a, const std::string& path) {
  if (const auto known = a.parsed_mat.find(path); known != a.parsed_mat.end()) return known->second;
  return a.parsed_mat.emplace(path, read_mat(path)).first->second;
}

/// read_table, with a .mat read only once per command.
ControllerTable table_file(const Args& a, const std::string& path, std::optional<double> target) {
  return path.ends_with(".mat") ? mat_table(mat_of(a, path), target, path) : read_table(path, target);
}

/// Says on stderr what a user may not expect: a table designed under another
/// config, or one that does not span [0, speed_max] (the robot then holds
/// its end values).
void warn_about(const Config& config, const Args& a, const ControllerTable& table) {
  const nlohmann::json& j = json_of(a, a.table_path);
  const bool mat = a.table_path.ends_with(".mat");
  // A .mat's C.config reads back as what the file format could keep of it.
  const nlohmann::json carried = mat ? mat_of(a, a.table_path).config : j.is_object() && j.contains("config") ? j["config"]
                                                                                                            : nlohmann::json();
  const nlohmann::json given = mat ? mat_round_trip(to_json(config)) : to_json(config);
  if (carried.is_object() && carried != given) {
    std::cerr << "ipwalk: warning: " << a.table_path << " was designed under another config than " << a.config_path
              << "; checking it under " << a.config_path << "\n";
  }
  const double first = table.speeds().front(), last = table.speeds().back();
  if (first > 0.0 || last < config.limits.speed_max) {
    std::cerr << "ipwalk: warning: " << a.table_path << " covers measured speeds [" << fixed(first) << ", " << fixed(last)
              << "] of [0, " << fixed(config.limits.speed_max) << "]; beyond, its end values hold\n";
  }
}

/// The table file, read and checked against the config's limits.
ControllerTable checked_table(const Config& config, const Args& a) {
  ControllerTable table = table_file(a, a.table_path, a.target);
  table.check_limits(config.limits, a.table_path);
  return table;
}

/// checked_table, with warnings about what it does not cover.
ControllerTable load_table(const Config& config, const Args& a) {
  ControllerTable table = checked_table(config, a);
  warn_about(config, a, table);
  return table;
}

/// The target a table file carries, if any: a JSON's "target" (design's
/// exports), or the wTarget of a one-column .mat.
std::optional<double> target_of(const Args& a, const std::string& table_path) {
  const nlohmann::json& j = json_of(a, table_path);
  if (j.is_object() && j.contains("target") && j["target"].is_number()) return j["target"].get<double>();
  if (table_path.ends_with(".mat")) {
    const MatTables& t = mat_of(a, table_path);
    return t.targets[mat_target_index(t, std::nullopt, table_path)];  // several columns: refused, listed
  }
  return std::nullopt;
}

/// A table without a target: a file that is no table says so first; a
/// table is refused for want of --target.
[[noreturn]] void require_target(const Config& config, const Args& a) {
  checked_table(config, a);
  throw InputError(a.table_path + ": --target is required (the table does not carry a target)");
}

/// A whole number or a finite number from an option's text, else InputError naming the option.
double number_option(const std::string& option, const std::string& text, bool integer) {
  const std::optional<double> x = parse_finite(text);
  if (!x || (integer && *x != std::floor(*x)))
    throw InputError(option + " must be " + (integer ? "an integer" : "a finite number") + ", got '" + text + "'");
  return *x;
}

int run_verify_family(const Config& config, const Args& a, const nlohmann::json& j);

int run_verify(const Config& config, Args a) {
  if (const nlohmann::json& j = json_of(a, a.table_path); j.is_object() && j.contains("members")) {
    return run_verify_family(config, a, j);
  }
  if (!a.target) a.target = target_of(a, a.table_path);
  if (!a.target) require_target(config, a);
  a.verify.cells = a.cells.value_or(config.verify_cells);
  const double scale = number_option("--scale", a.scale, false);
  if (!(scale > 0.0 && scale <= 100.0)) throw InputError("verify: --scale must lie in (0, 100], got " + a.scale);
  const ControllerTable table = load_table(config, a);
  const VerifyReport report =
      verify(scaled(config, scale), a.verify_float ? table.in_binary32() : table, *a.target, a.verify);
  progress_done(a);
  if (scale != 1.0) std::cout << "under " << a.scale << " x D\n";
  if (a.verify_float) std::cout << "as a float robot evaluates it (nodes rounded to float, interpolation in float)\n";
  print_verify(a.table_path, report, std::cout);
  if (!a.json_path.empty()) {
    write_json(a.json_path, exported("ipwalk-verify", scaled(config, scale), a.config_path,
                                     {{"table", a.table_path}, {"cells", a.verify.cells}, {"seed", a.verify.seed},
                                      {"search", a.verify.search}, {"samples", a.verify.samples}, {"scale", scale},
                                      {"float", a.verify_float}},
                                     to_json(report)));
  }
  return report.certified ? 0 : 1;
}

int run_simulate(const Config& config, const Args& a) {
  const SimulationReport report = simulate(config, load_table(config, a), a.simulate);
  progress_done(a);
  if (report.timed_out) {
    std::cout << "TIME LIMIT reached: " << report.runs << " of " << a.simulate.runs << " runs done\n";
  }
  print_simulation(a.table_path, report, std::cout);
  if (report.steady && report.steady->samples > 0) {
    const SteadySpeed& steady = *report.steady;
    std::cout << "  steady-state speed (steps " << steady.from_step << " on, Monte Carlo): mean " << fixed(steady.mean)
              << " rad/s, 5-95 % [" << fixed(steady.p05) << ", " << fixed(steady.p95) << "]\n";
  }
  if (!a.json_path.empty()) {
    write_json(a.json_path, exported("ipwalk-simulate", config, a.config_path,
                                     {{"table", a.table_path}, {"runs", a.simulate.runs}, {"steps", a.simulate.steps},
                                      {"seed", a.simulate.seed},
                                      {"steady_from", a.simulate.steady_from ? nlohmann::json(*a.simulate.steady_from) : nlohmann::json()},
                                      {"target", a.target ? nlohmann::json(*a.target) : nlohmann::json()}},
                                     to_json(report)));
  }
  return report.falls > 0 || report.timed_out ? 1 : 0;  // "no": a fall was seen (or unknown: not all runs done)
}

std::string bound_text(double x, bool probability) {
  if (std::isnan(x)) return "unknown";
  if (!std::isfinite(x)) return "inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, probability ? "%.3g" : "%.4g", x);
  return buf;
}

int run_markov(const Config& config, Args a) {
  const double bins = number_option("--bins", a.bins, true);
  if (bins <= 0 || bins > MarkovOptions::kMaxBins)
    throw InputError("markov: --bins must be in [1, " + std::to_string(MarkovOptions::kMaxBins) + "], got " + a.bins);
  a.markov.bins = static_cast<int>(bins);
  a.markov.scale = number_option("--scale", a.scale, false);
  a.markov.distribution = markov_distribution_from_string(a.distribution);
  a.markov.transitions = markov_transitions_from_string(a.transitions);
  check(a.markov);
  a.markov.target = a.target ? a.target : target_of(a, a.table_path);
  const MarkovReport r = markov(config, load_table(config, a), a.markov);
  progress_done(a);
  if (r.timed_out) std::cout << "TIME LIMIT reached: the chain is unfinished, every bound below is unknown\n";
  std::cout << "markov " << a.table_path << ": " << r.bins << " bins, scale " << r.scale << ", distribution "
            << to_string(r.distribution) << ", goal set " << range_text(r.goal_set) << ", " << r.leg_strata
            << (r.leg_strata == 1 ? " leg-length stratum" : " leg-length strata")
            << (r.splitting_cut_short ? " (the time limit stopped the splitting)\n" : "\n");
  const auto row = [&](const char* what, const MarkovBounds& b, bool probability) {
    std::cout << "  " << what << ": [" << bound_text(b.lower, probability) << ", " << bound_text(b.upper, probability)
              << "] (estimate " << bound_text(b.estimate, probability) << ")\n";
  };
  std::cout << "  uniform start speed, proved [lower, upper]:\n";
  row("expected steps to a fall   ", r.mean_steps_to_fall, false);
  row("fall within 1000 steps     ", r.fall_within_horizon_mean, true);
  row("falls per step, steady     ", r.fall_per_step_steady, true);
  if (r.goal_set) row("expected steps to goal set ", r.mean_steps_to_goal, false);
  else std::cout << "  expected steps to goal set : no goal set (give --target, or a design .json that carries one)\n";
  std::cout << "  chain " << fixed(r.chain_seconds) << " s, solve " << fixed(r.solve_seconds) << " s, total "
            << fixed(r.seconds) << " s\n";
  if (!a.json_path.empty()) {
    write_json(a.json_path, exported("ipwalk-markov", config, a.config_path,
                                     {{"table", a.table_path}, {"bins", a.markov.bins}, {"scale", a.markov.scale},
                                      {"distribution", to_string(a.markov.distribution)},
                                      {"transitions", to_string(a.markov.transitions)},
                                      {"refine_ratio", a.markov.refine_ratio}, {"leg_strata", r.leg_strata},
                                      {"splitting_cut_short", r.splitting_cut_short}},
                                     to_json(r)));
  }
  return r.timed_out ? 1 : 0;
}

int run_robustness(const Config& config, Args a) {
  RobustnessOptions o;
  o.scales = parse_scales(a.scales);
  const double bins = number_option("--bins", a.robust_bins, true);
  if (bins <= 0 || bins > MarkovOptions::kMaxBins)
    throw InputError("robustness: --bins must be in [1, " + std::to_string(MarkovOptions::kMaxBins) + "], got " + a.robust_bins);
  o.markov.bins = static_cast<int>(bins);
  o.markov.distribution = markov_distribution_from_string(a.distribution);
  o.markov.transitions = markov_transitions_from_string(a.transitions);
  check(o.markov);
  o.targets = a.targets.empty() ? config.targets : a.targets;
  o.time_limit = a.time_limit;
  o.progress = a.markov.progress;
  std::vector<std::pair<std::string, ControllerTable>> tables;
  for (const std::string& path : a.tables) {
    a.table_path = path;
    tables.emplace_back(path, load_table(config, a));
  }
  const RobustnessReport r = robustness(config, tables, o);
  progress_done(a);
  for (const RobustnessCurve& c : r.tables) {
    std::cout << "robustness " << c.table << " (" << o.markov.bins << " bins, proved [lower, upper] (estimate)):\n"
              << "| scale | mean steps to a fall | fall within 1000 steps |\n|---|---|---|\n";
    for (const RobustnessPoint& p : c.points)
      std::cout << "| " << fixed(p.scale, 2) << " | [" << bound_text(p.mean_steps_to_fall.lower, false) << ", "
                << bound_text(p.mean_steps_to_fall.upper, false) << "] (" << bound_text(p.mean_steps_to_fall.estimate, false)
                << ") | [" << bound_text(p.fall_within_1000_steps.lower, true) << ", "
                << bound_text(p.fall_within_1000_steps.upper, true) << "] ("
                << bound_text(p.fall_within_1000_steps.estimate, true) << ") |\n";
  }
  for (const CertifiedScale& s : r.largest_certified_scale) {
    std::cout << "target " << fixed(s.target) << ": largest certified scale "
              << (std::isnan(s.scale) ? std::string("unknown (time limit)") : fixed(s.scale, 3)) << "\n";
    if (s.table && !a.robust_out.empty()) {
      std::filesystem::create_directories(a.robust_out);
      const std::string path = a.robust_out + "/" + config.name + "-w" + fixed(s.target) + "-scale" + fixed(s.scale, 3) + ".csv";
      write_text(path, table_to_csv(*s.table));
      std::cout << "  wrote " << path << "\n";
    }
  }
  std::cout << "total " << fixed(r.seconds) << " s\n";
  if (!a.json_path.empty()) {
    write_json(a.json_path, exported("ipwalk-robustness", config, a.config_path,
                                     {{"tables", a.tables}, {"scales", a.scales}, {"bins", o.markov.bins},
                                      {"distribution", to_string(o.markov.distribution)}},
                                     to_json(r)));
  }
  // "Unknown" (the time limit came first) is not an answer.
  bool unknown = false;
  for (const RobustnessCurve& c : r.tables)
    for (const RobustnessPoint& p : c.points) unknown = unknown || std::isnan(p.mean_steps_to_fall.estimate);
  for (const CertifiedScale& s : r.largest_certified_scale) unknown = unknown || std::isnan(s.scale);
  return unknown ? 1 : 0;
}

/// --max-steps: a positive count or "none".
std::optional<int> parse_max_steps(const std::string& text) {
  if (text == "none") return std::nullopt;
  try {
    std::size_t used = 0;
    const int k = std::stoi(text, &used);
    if (used == text.size() && k >= 1) return k;
  } catch (const std::exception&) {
  }
  throw InputError("design: --max-steps must be a positive integer or 'none', got '" + text + "'");
}

/// A double that reads back exactly.
std::string exact(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

/// What a robot's code may want beside the table: version, target, goal set,
/// worst-case steps, speed range and the box D the certificate holds for.
/// `r`: the certificate of the header's own arithmetic (the float one for the float header).
std::vector<std::pair<std::string, std::string>> header_defines(const DesignedController& c, const VerifyReport& r,
                                                                const Config& config,
                                                                const std::optional<double>& fall_free_scale) {
  const Disturbance& d = config.disturbance;
  const bool certified = c.table && r.certified && r.max_steps_to_goal.has_value();
  std::vector<std::pair<std::string, std::string>> out = {
      {"IPWALK_VERSION", std::string("\"") + ipwalk::version + "\""},
      {"CERTIFIED", certified ? "1" : "0"},
      {"TARGET", exact(c.target)},
      {"SPEED_MIN", "0.0"},
      {"SPEED_MAX", exact(config.limits.speed_max)},
      {"D_LEG_LENGTH", exact(d.leg_length)},
      {"D_PUSH_OFF", exact(d.push_off)},
      {"D_STEP_ANGLE", exact(d.step_angle)},
      {"D_SPEED", exact(d.speed)}};
  if (r.goal_set) {
    out.push_back({"GOAL_SET_LO", exact((*r.goal_set)[0])});
    out.push_back({"GOAL_SET_HI", exact((*r.goal_set)[1])});
  }
  if (r.max_steps_to_goal) out.push_back({"MAX_STEPS_TO_GOAL", std::to_string(*r.max_steps_to_goal)});
  // Proved fall-free (every speed kept in [SPEED_MIN, SPEED_MAX]) under this many times D.
  if (certified && fall_free_scale && *fall_free_scale >= 1.0) out.push_back({"FALL_FREE_SCALE", exact(*fall_free_scale)});
  return out;
}

/// The controller's C headers: `<stem>.h` in double and, with a float
/// certificate, `<stem>-float.h` in float, each saying what its own proof covers.
void write_headers(const DesignedController& c, const Config& config, const Args& a, const std::string& stem) {
  const auto comment = [&](const VerifyReport& r, const char* arithmetic) {
    return c.name + ": target " + fixed(c.target, 6) + " rad/s, " + (r.certified ? "certified" : "NOT certified") +
           " by ipwalk in " + arithmetic + " over the disturbance box of " + a.config_path;
  };
  write_text(stem + ".h", table_to_c_header(*c.table, c_symbol(c.name), comment(c.certificate, "double"),
                                            header_defines(c, c.certificate, config, c.fall_free_scale)));
  if (c.float_table && c.float_certificate) {
    write_text(stem + "-float.h",
               table_to_c_header(*c.float_table, c_symbol(c.name + "_f32"), comment(*c.float_certificate, "float"),
                                 header_defines(c, *c.float_certificate, config, c.float_fall_free_scale)));
  }
}

nlohmann::json design_settings(const Args& a) {
  return {{"max_steps", a.max_steps},
          {"objective", a.objective},
          {"safe_scale", a.safe_scale},
          {"max_slope", {{"push_off", a.design.max_slope.push_off ? nlohmann::json(*a.design.max_slope.push_off) : nlohmann::json()},
                         {"step_angle", a.design.max_slope.step_angle ? nlohmann::json(*a.design.max_slope.step_angle) : nlohmann::json()}}},
          {"max_nodes", a.design.max_nodes ? nlohmann::json(*a.design.max_nodes) : nlohmann::json("config")},
          {"excesses", a.design.excesses},
          {"attempts", a.design.attempts},
          {"verify", {{"cells", "config"}, {"edge_parts", a.design.verify.edge_parts},
                      {"edge_rounds", a.design.verify.edge_rounds}, {"seed", a.design.verify.seed}}},
          {"certify_front", a.design.certify_front}};
}

/// The output folder, made (or found) before any work: a path that is a
/// file, or a folder that cannot be made, fails at once.
void prepare_out_dir(const std::string& dir) {
  std::error_code error;
  if (std::filesystem::exists(dir, error) && !std::filesystem::is_directory(dir, error)) {
    throw InputError("--out " + dir + ": exists and is not a folder");
  }
  std::filesystem::create_directories(dir, error);
  if (error) throw InputError("--out " + dir + ": cannot create the folder: " + error.message());
  const std::filesystem::path probe = std::filesystem::path(dir) / ".ipwalk-write-test";
  if (!std::ofstream(probe)) throw InputError("--out " + dir + ": the folder is not writable");
  std::filesystem::remove(probe, error);
}

/// An output file's folder must exist and the path must not be a folder:
/// checked before any work, without creating anything.
void check_output_file(const std::string& path, const std::string& option) {
  std::error_code error;
  const std::filesystem::path p(path);
  const std::filesystem::path folder = p.has_parent_path() ? p.parent_path() : std::filesystem::path(".");
  if (std::filesystem::is_directory(p, error)) throw InputError(option + " " + path + ": is a folder, not a file");
  if (!std::filesystem::is_directory(folder, error)) {
    throw InputError(option + " " + path + ": the folder " + folder.string() + " does not exist");
  }
  if (access(folder.c_str(), W_OK) != 0) throw InputError(option + " " + path + ": the folder is not writable");
}

/// The .mat's C.stability: per target (one column each) the goal set's
/// bounds (NaN: none), the worst-case steps into it (NaN: none), whether it
/// is certified, and how the goal sets were found.
nlohmann::json mat_stability(const std::string& method, const std::vector<std::optional<Range>>& goal_sets,
                             const std::vector<std::optional<int>>& steps, const std::vector<bool>& certified) {
  nlohmann::json lower = nlohmann::json::array(), upper = nlohmann::json::array(), worst = nlohmann::json::array(),
                 proved = nlohmann::json::array();
  for (std::size_t k = 0; k < goal_sets.size(); ++k) {
    lower.push_back(goal_sets[k] ? nlohmann::json((*goal_sets[k])[0]) : nlohmann::json());
    upper.push_back(goal_sets[k] ? nlohmann::json((*goal_sets[k])[1]) : nlohmann::json());
    worst.push_back(steps[k] ? nlohmann::json(*steps[k]) : nlohmann::json());
    proved.push_back(certified[k] ? 1 : 0);
  }
  return {{"method", method}, {"goalSetLower", lower}, {"goalSetUpper", upper}, {"maxStepsToGoal", worst},
          {"certified", proved}};
}

int run_design(const Config& config, Args a) {
  a.design.max_steps = parse_max_steps(a.max_steps);
  a.design.objective = a.objective == "width" ? GoalMeasure::width : GoalMeasure::radius;
  if (a.safe_scale != "auto") a.design.safe_scale = number_option("design --safe-scale", a.safe_scale, false);  // range: design()
  prepare_out_dir(a.out_dir);
  const bool terminal = isatty(STDERR_FILENO) != 0;
  const DesignReport report = design(config, a.targets, a.design, [&](const std::string& message) {
    if (terminal) std::cerr << "  ... " << message << "\n";
  });
  int written = 0;
  for (const DesignedController& c : report.controllers) {
    if (!c.table) continue;
    const std::string stem = (std::filesystem::path(a.out_dir) / c.name).string();
    write_text(stem + ".csv", table_to_csv(*c.table));
    nlohmann::json j = to_json(c, config);
    j["config_file"] = a.config_path;
    j["settings"] = design_settings(a);
    j["reproduce"] = "ipwalk design " + a.config_path + " --target " + exact(c.target) + " --max-steps " + a.max_steps +
                     " --objective " + a.objective + " --safe-scale " + a.safe_scale +
                     (a.design.max_slope.push_off ? " --max-slope-push-off " + exact(*a.design.max_slope.push_off) : std::string()) +
                     (a.design.max_slope.step_angle ? " --max-slope-step-angle " + exact(*a.design.max_slope.step_angle) : std::string()) +
                     (a.design.max_nodes ? " --max-nodes " + std::to_string(*a.design.max_nodes) : std::string());
    write_json(stem + ".json", j);
    write_headers(c, config, a, stem);
    if (a.format == "mat") {
      MatTables mat;
      mat.speeds = c.table->speeds();
      mat.targets = {c.target};
      mat.push_off = {c.table->push_off()};
      mat.step_angle = {c.table->step_angle()};
      mat.config = to_json(config);
      mat.stability = mat_stability("ipwalk verify (proved over D)", {c.certificate.goal_set},
                                    {c.certificate.max_steps_to_goal}, {c.certified()});
      write_mat(stem + ".mat", mat);
    }
    ++written;
  }
  write_json((std::filesystem::path(a.out_dir) / "report.json").string(),
             exported("ipwalk-design-report", config, a.config_path, design_settings(a), to_json(report, a.config_path)));
  print_design(report, a.design.objective, std::cout);
  for (const DesignedController& c : report.controllers) {
    if (c.timed_out && !c.certified()) std::cout << "TIME LIMIT reached: " << c.name << " is not certified (unknown)\n";
  }
  std::cout << "wrote " << written << " controllers (.csv, .json, .h, -float.h) and report.json to " << a.out_dir << "\n";
  const bool all = std::all_of(report.controllers.begin(), report.controllers.end(),
                               [](const DesignedController& c) { return c.certified(); });
  return all ? 0 : 1;
}

void print_matrix(const Family& f, std::ostream& out) {
  out << "switching matrix: worst-case steps from row's goal set into column's (- = never)\n| from \\ to |";
  for (const FamilyMember& m : f.members) out << " " << fixed(m.design.target, 2) << " |";
  out << "\n|---|";
  for (std::size_t j = 0; j < f.members.size(); ++j) out << "---|";
  out << "\n";
  for (std::size_t i = 0; i < f.members.size(); ++i) {
    out << "| " << fixed(f.members[i].design.target, 2) << " |";
    for (const std::optional<int>& s : f.steps[i]) out << " " << steps_text(s) << " |";
    out << "\n";
  }
}

void print_family(const Family& f, std::ostream& out) {
  out << "| member | target (rad/s) | certified | goal set (rad/s) | width | worst-case steps | fall-free up to | nodes | "
         "seconds |\n"
      << "|---|---|---|---|---|---|---|---|---|\n";
  for (std::size_t j = 0; j < f.members.size(); ++j) {
    const DesignedController& c = f.members[j].design;
    const std::optional<Range>& g = c.certificate.goal_set;
    out << "| " << j << " " << c.name << " | " << fixed(c.target) << " | " << (c.certified() ? "yes" : "NO") << " | "
        << (g ? "[" + fixed((*g)[0]) + ", " + fixed((*g)[1]) + "]" : std::string("none")) << " | "
        << (g ? fixed((*g)[1] - (*g)[0]) : std::string("-")) << " | " << steps_text(c.certificate.max_steps_to_goal)
        << " | " << (c.fall_free_scale ? proved_scale_text(*c.fall_free_scale) + " x D" : std::string("-")) << " | "
        << (c.table ? std::to_string(c.table->size()) : std::string("-")) << " | " << fixed(c.seconds, 3)
        << " |\n";
  }
  print_matrix(f, out);
  out << f.plans.size() << " speed changes are faster through intermediate members";
  for (std::size_t k = 0; k < std::min<std::size_t>(f.plans.size(), 5); ++k) {
    const SwitchPlan& p = f.plans[k];
    out << (k == 0 ? ", e.g." : ";") << " " << fixed(f.members[static_cast<std::size_t>(p.from)].design.target, 2) << " -> "
        << fixed(f.members[static_cast<std::size_t>(p.to)].design.target, 2) << ": " << p.steps << " via";
    for (std::size_t r = 1; r + 1 < p.route.size(); ++r) out << " " << fixed(f.members[static_cast<std::size_t>(p.route[r])].design.target, 2);
    out << " (direct " << steps_text(p.direct) << ")";
  }
  out << "\ncommon grid " << f.speeds.size() << " speeds; resampling moves the controls by at most "
      << f.resampling_error << " (widening " << f.designed_under.push_off - f.config.disturbance.push_off << ")\n"
      << (f.complete() ? "COMPLETE: every member certified, every switch proved" : "NOT COMPLETE") << " ("
      << fixed(f.seconds, 3) << " s)\n";
}

int run_family(const Config& config, const Args& a) {
  FamilyOptions o;
  o.design.max_steps = parse_max_steps(a.max_steps);
  o.design.threads = a.design.threads;
  o.design.time_limit = a.design.time_limit;
  const std::vector<double> targets = parse_target_range(a.target_range, config);
  prepare_out_dir(a.out_dir);
  const Family f = design_family(config, targets, o);
  const std::filesystem::path dir(a.out_dir);
  nlohmann::json j = to_json(f);
  j["config_file"] = a.config_path;
  j["settings"] = {{"targets", a.target_range}, {"design", design_settings(a)}};
  write_json((dir / "family.json").string(), j);
  write_text((dir / "family.csv").string(), family_to_csv(f));
  write_text((dir / "family-switching.csv").string(), switching_to_csv(f));
  write_text((dir / "family.h").string(), family_to_c_header(f, c_symbol(config.name + "_family")));
  if (a.format == "mat") {
    MatTables mat = family_to_mat(f);
    mat.config = to_json(config);
    std::vector<std::optional<Range>> goals;
    std::vector<std::optional<int>> steps;
    std::vector<bool> certified;
    for (const FamilyMember& m : f.members) {
      goals.push_back(m.design.certificate.goal_set);
      steps.push_back(m.design.certificate.max_steps_to_goal);
      certified.push_back(m.design.certified());
    }
    mat.stability = mat_stability("ipwalk verify (proved over D)", goals, steps, certified);
    write_mat((dir / "family.mat").string(), mat);
  }
  print_family(f, std::cout);
  std::cout << "wrote family.json, family.csv, family-switching.csv, family.h" << (a.format == "mat" ? ", family.mat" : "")
            << " to " << a.out_dir << "\n";
  return f.complete() ? 0 : 1;
}

int run_verify_family(const Config& config, const Args& a, const nlohmann::json& j) {
  VerifyOptions o = a.verify;
  if (a.cells) o.cells = *a.cells;
  const FamilyCheck check = verify_family(config, j, a.table_path, o);
  std::cout << "verify family " << a.table_path << ": " << check.certificates.size() << " members, each verified under "
            << a.config_path << "\n";
  for (std::size_t k = 0; k < check.certificates.size(); ++k) {
    const VerifyReport& r = check.certificates[k];
    std::cout << "  member " << k << " target " << fixed(r.target) << ": " << (r.certified ? "CERTIFIED" : "NOT CERTIFIED")
              << ", goal set " << range_text(r.goal_set) << ", worst-case steps " << steps_text(r.max_steps_to_goal)
              << " (" << fixed(r.seconds, 3) << " s)\n";
  }
  for (const std::string& p : check.problems) std::cout << "  NOT CONFIRMED: " << p << "\n";
  std::cout << "  " << (check.confirmed() ? "CONFIRMED: every member and every switching entry re-proved" : "NOT CONFIRMED")
            << "\n";
  return check.confirmed() ? 0 : 1;
}

int run_limits(const Config& config, const Args& a) {
  LimitsOptions o;
  o.threads = a.design.threads;
  o.steps = a.limit_steps;
  o.progress = a.verify.progress;
  o.verify.deadline = Deadline(a.design.time_limit, "limits").when();  // no certificate finished past it
  const LimitsReport report = limits(config, a.targets, o);
  progress_done(a);
  print_limits(report, std::cout);
  if (report.timed_out) {
    std::cout << "time limit reached: bounds marked * stopped early (still proved, but weaker); a '-' was not reached\n";
  }
  if (!a.json_path.empty()) {
    write_json(a.json_path, exported("ipwalk-limits", config, a.config_path, {{"targets", a.targets}}, to_json(report)));
  }
  // Every target bracketed: both bounds proved / certified.
  const bool all = std::all_of(report.targets.begin(), report.targets.end(), [](const TargetLimits& t) {
    return t.width_bound && t.radius_bound && t.width_upper() && t.radius_upper();
  });
  return all && !report.timed_out ? 0 : 1;
}

int run_nlp(const Config& config, const Args& a) {
  prepare_out_dir(a.out_dir);
  const int n = a.points.value_or(config.table_points);
  std::vector<NlpTable> tables;
  double total = 0.0;
  int solved = 0, all = 0, restarted = 0;
  MatTables mat;
  std::vector<std::optional<Range>> paper_goals;
  bool same_speeds = true;
  std::cout << "| controller | target (rad/s) | points solved | restarts | ms per point | seconds |\n"
            << "|---|---|---|---|---|---|\n";
  const Deadline limit(a.time_limit, "nlp");
  for (double t : config.targets) {
    NlpOptions options = a.nlp;
    options.time_limit = limit.seconds_left();
    const NlpTable nlp = design_nlp(config, t, n, options);
    progress_done(a);
    total += nlp.seconds;
    int ok = 0, again = 0;
    for (const NlpPoint& p : nlp.points) {
      ok += p.solved;
      again += p.attempts > 1;
    }
    solved += ok;
    all += static_cast<int>(nlp.points.size());
    restarted += again;
    if (const auto table = nlp.table()) {
      write_text((std::filesystem::path(a.out_dir) / (nlp.name + ".csv")).string(), table_to_csv(*table));
      if (mat.speeds.empty()) mat.speeds = table->speeds();
      same_speeds = same_speeds && mat.speeds == table->speeds();
      mat.targets.push_back(t);
      mat.push_off.push_back(table->push_off());
      mat.step_angle.push_back(table->step_angle());
      if (a.format == "mat") paper_goals.push_back(paper_check(config, *table, t).goal_set);
    }
    tables.push_back(nlp);
    std::cout << "| " << nlp.name << " | " << fixed(t) << " | " << ok << " / " << nlp.points.size() << " | " << again
              << " | " << fixed(1e3 * nlp.seconds / static_cast<double>(nlp.points.size()), 1) << " | "
              << fixed(nlp.seconds, 3) << " |\n";
    for (const NlpPoint& p : nlp.points) {
      if (!p.solved && p.attempts == 0) {
        std::cout << "NOT SOLVED: " << nlp.name << " at omega " << fixed(p.speed, 4) << ": " << p.status << "\n";
      } else if (!p.solved) {
        std::cout << "FAILED: " << nlp.name << " at omega " << fixed(p.speed, 4) << ": Ipopt " << p.status << " after "
                  << p.attempts << " starts\n";
      }
    }
  }
  if (a.format == "mat") {
    if (!same_speeds) throw InputError("nlp: --format mat needs every target's table on the same speeds (some points failed)");
    mat.config = to_json(config);
    mat.stability = mat_stability("the paper's check (sampled at the grid points, eq. 17): not a proof", paper_goals,
                                  std::vector<std::optional<int>>(paper_goals.size()),
                                  std::vector<bool>(paper_goals.size(), false));
    write_mat((std::filesystem::path(a.out_dir) / (config.name + "-nlp.mat")).string(), mat);
  }
  write_json((std::filesystem::path(a.out_dir) / "report.json").string(),
             exported("ipwalk-nlp-report", config, a.config_path, {{"points", n}}, to_json(tables, a.config_path)));
  std::cout << solved << " of " << all << " points solved, " << restarted << " needed restarts; " << fixed(total, 3)
            << " s, " << fixed(1e3 * total / std::max(1, all), 1) << " ms per point; wrote " << a.out_dir << "\n";
  return solved == all ? 0 : 1;
}

int run_paper_check(const Config& config, Args a) {
  if (!a.target) a.target = target_of(a, a.table_path);
  if (!a.target) require_target(config, a);
  if (!(*a.target >= 0.0 && *a.target <= config.limits.speed_max)) {
    throw InputError("paper-check: --target " + std::to_string(*a.target) + " is outside [0, speed_max]");
  }
  const PaperCheck c = paper_check(config, load_table(config, a), *a.target);
  std::cout << "paper's check of " << a.table_path << " (sampling, not a proof): " << c.points.size() << " grid points, "
            << (c.falls ? "a sampled disturbance FALLS" : "no sampled fall") << "; goal set "
            << (c.goal_set ? "[" + fixed((*c.goal_set)[0]) + ", " + fixed((*c.goal_set)[1]) + "]" : std::string("none"))
            << "\n";
  if (!a.json_path.empty()) {
    write_json(a.json_path, exported("ipwalk-paper-check", config, a.config_path,
                                     {{"table", a.table_path}, {"target", *a.target}}, to_json(c)));
  }
  return c.falls ? 1 : 0;
}

int run_compare(const Config& config, const Args& a) {
  // A .mat file gives each target its nearest column; a CSV or JSON table
  // serves every target.
  std::vector<ControllerTable> extra;
  for (std::size_t k = 0; !a.extra_table.empty() && k < config.targets.size(); ++k) {
    extra.push_back(table_file(a, a.extra_table, config.targets[k]));
    extra.back().check_limits(config.limits, a.extra_table);
  }
  const std::vector<TargetComparison> result =
      compare(config, a.compare, extra, std::filesystem::path(a.extra_table).filename().string());
  progress_done(a);
  for (const TargetComparison& c : result) std::cout << to_markdown(c) << "\n";
  if (!a.json_path.empty()) {
    write_json(a.json_path, exported("ipwalk-compare", config, a.config_path,
                                     {{"runs", a.compare.simulate.runs}, {"steps", a.compare.simulate.steps},
                                      {"seed", a.compare.simulate.seed}, {"table", a.extra_table},
                                      {"markov_bins", a.compare.markov_bins}},
                                     to_json(result, a.config_path)));
  }
  return 0;
}

/// What the subcommands' options share: whole-number ranges, the seed
/// check, and the positional and --time-limit arguments.
struct OptionKit {
  Args& a;
  // Whole-number ranges that print as such (CLI11's own print DBL_MAX in full).
  const CLI::Range non_negative = CLI::Range(0, std::numeric_limits<int>::max());
  const CLI::Range positive = CLI::Range(1, std::numeric_limits<int>::max());
  // More threads than this only cost memory and start-up (results never depend on the count).
  const CLI::Range threads = CLI::Range(0, ipwalk::detail::kMaxThreads);
  // Seeds are unsigned 64-bit: "-1" would wrap silently.
  const CLI::Validator seed = CLI::Validator(
      [](std::string& text) { return text.rfind('-', 0) == 0 ? "must be a non-negative integer, got " + text : std::string(); },
      "SEED");
  const std::string certifying = " in all: a controller whose certificate is not finished by then is not certified";

  void config(CLI::App* cmd) const {
    cmd->add_option("config", a.config_path, "parameter file (YAML)")->required()->check(CLI::ExistingFile);
  }
  void table(CLI::App* cmd) const {
    cmd->add_option("table", a.table_path, "controller table (.csv, .json, .mat)")->required()->check(CLI::ExistingFile);
  }
  /// --time-limit: seconds, 0 = none; `what` says what is left unknown past it.
  void time_limit(CLI::App* cmd, double& seconds, const std::string& what) const {
    cmd->add_option("--time-limit", seconds, "stop after this many seconds" + what + " (0 = none)")
        ->check(CLI::Range(0.0, Deadline::kMaxSeconds));
  }
};

/// The subcommands, once added.
struct Commands {
  CLI::App *verify = nullptr, *simulate = nullptr, *design = nullptr, *limits = nullptr, *family = nullptr,
           *nlp = nullptr, *check = nullptr, *plot = nullptr, *compare = nullptr, *markov = nullptr,
           *robust = nullptr;
};

/// verify and simulate: the commands that take one table.
void add_table_commands(CLI::App& app, const OptionKit& k, Commands& c) {
  c.verify = app.add_subcommand("verify", "Prove a controller table fall-free over D, or refute it");
  k.config(c.verify);
  k.table(c.verify);
  c.verify->add_option("--target", k.a.target,
                         "target speed w*, rad/s (for .mat: also picks the nearest column; default: the target a "
                         "design .json carries)");
  c.verify->add_option("--cells", k.a.cells, "true-speed cells (default: the config's verify.cells)")
      ->check(CLI::Range(1, kMaxCells));
  c.verify->add_option("--seed", k.a.verify.seed, "seed of the counterexample search")->check(k.seed);
  c.verify->add_option("--threads", k.a.verify.threads, "threads (0 = all cores)")->check(k.threads);
  c.verify->add_option("--json", k.a.json_path, "write the report as JSON");
  c.verify->add_option("--scale", k.a.scale, "prove it under this many times D (default 1)");
  c.verify->add_flag("--float", k.a.verify_float,
                     "prove the table as the float header evaluates it (nodes rounded to float, float arithmetic)");
  k.time_limit(c.verify, k.a.verify.time_limit, ", leaving the cells not yet analysed unknown");

  c.simulate = app.add_subcommand("simulate", "The paper's Monte Carlo test of a controller table");
  k.config(c.simulate);
  k.table(c.simulate);
  c.simulate->add_option("--runs", k.a.simulate.runs, "simulations")->check(k.non_negative);
  c.simulate->add_option("--steps", k.a.simulate.steps, "steps per simulation")->check(k.non_negative);
  c.simulate->add_option("--seed", k.a.simulate.seed, "master seed")->check(k.seed);
  c.simulate->add_option("--threads", k.a.simulate.threads, "threads (0 = all cores)")->check(k.threads);
  c.simulate->add_option("--target", k.a.target, "for .mat tables: the wTarget column nearest to this");
  c.simulate->add_option("--steady-from", k.a.simulate.steady_from,
                         "report the speed walked at (mean, 5-95 %) over the steps from this one on (default 100)")
      ->capture_default_str()
      ->check(k.non_negative);
  k.time_limit(c.simulate, k.a.simulate.time_limit, "; runs not started are not run, exit 1");
  c.simulate->add_option("--json", k.a.json_path, "write the report as JSON");

}

/// design, limits, family, nlp and paper-check: the commands that design
/// tables (or bound what any design can do), and the paper's own check.
void add_design_commands(CLI::App& app, const OptionKit& k, Commands& c) {
  c.design = app.add_subcommand("design", "Design certified controllers with the reachability engine");
  k.config(c.design);
  c.design->add_option("--out", k.a.out_dir, "output folder (default: results)");
  c.design->add_option("--target", k.a.targets, "target speeds, rad/s (default: the config's)");
  c.design->add_option("--max-steps", k.a.max_steps,
                         "export the smallest certified goal set entered within this many worst-case steps, or 'none' "
                         "for the smallest with any finite count (default 3)");
  c.design->add_option("--objective", k.a.objective,
                       "what 'smallest goal set' means: radius (the largest distance from the target to its edges; "
                       "ties by width) or width (default radius)")
      ->check(CLI::IsMember({"radius", "width"}));
  c.design->add_option("--safe-scale", k.a.safe_scale,
                       "a margin beyond D: also keep every speed fall-free under this many times D, proved by the "
                       "verifier; goal set and steps stay those proved under D. 1 = none; auto (default): per target "
                       "the largest of 1.5, 1.3, 1.2, 1.1 costing at most 10 % in the objective's measure");
  c.design->add_option("--max-slope-push-off", k.a.design.max_slope.push_off,
                       "a limit on the table's push-off slope, kg m/s per rad/s of measured speed (default: none)")
      ->check(CLI::PositiveNumber);
  c.design->add_option("--max-slope-step-angle", k.a.design.max_slope.step_angle,
                       "a limit on the table's step-angle slope, rad per rad/s of measured speed (default: none)")
      ->check(CLI::PositiveNumber);
  c.design->add_option("--max-nodes", k.a.design.max_nodes, "most table nodes (default: the config's engine.max_nodes)")
      ->check(CLI::Range(4, 100000));
  c.design->add_flag("--steps-bound", k.a.design.steps_bound,
                       "also prove the width bound of goal sets entered within each design's worst-case steps (1-11 s a target)");
  c.design->add_flag("--certify-front", k.a.design.certify_front,
                       "also build and certify a table for every point of the steps front (slower)");
  c.design->add_option("--threads", k.a.design.threads, "threads (0 = all cores)")->check(k.threads);
  c.design->add_option("--format", k.a.format, "also write the tables as: csv (always), mat")->check(CLI::IsMember({"csv", "mat"}));
  k.time_limit(c.design, k.a.design.time_limit, k.certifying);

  c.limits = app.add_subcommand(
      "limits", "Proved lower bounds on the goal set any static feedback can hold, and certified upper bounds");
  k.config(c.limits);
  c.limits->add_option("--target", k.a.targets, "target speeds, rad/s (default: the config's)");
  c.limits->add_option("--threads", k.a.design.threads, "threads (0 = all cores)")->check(k.threads);
  c.limits
      ->add_option("--steps", k.a.limit_steps,
                   "also prove the width and radius bounds of goal sets every speed enters within K worst-case steps "
                   "(the radius 0.1-1.5 s a target, the width 10-40 s)")
      ->check(CLI::Range(1, 20));
  c.limits->add_option("--json", k.a.json_path, "write the bounds as JSON");
  k.time_limit(c.limits, k.a.design.time_limit, k.certifying);

  c.family = app.add_subcommand("family", "A certified family of controllers and the proved switching matrix");
  k.config(c.family);
  c.family->add_option("--targets", k.a.target_range, "LO:HI:N: N targets from LO to HI, rad/s")->required();
  c.family->add_option("--max-steps", k.a.max_steps, "each member: the narrowest goal set within K worst-case steps, or 'none'");
  c.family->add_option("--out", k.a.out_dir, "output folder (default: results-family)");
  c.family->add_option("--format", k.a.format, "also write the family as: csv (always), mat")->check(CLI::IsMember({"csv", "mat"}));
  c.family->add_option("--threads", k.a.design.threads, "threads (0 = all cores)")->check(k.threads);
  k.time_limit(c.family, k.a.design.time_limit, k.certifying);

  c.nlp = app.add_subcommand("nlp", "The paper's NLP design (Ipopt), one table per target");
  k.config(c.nlp);
  c.nlp->add_option("--out", k.a.out_dir, "output folder (default: results-nlp)");
  c.nlp->add_option("--points", k.a.points, "evenly spaced table speeds (default: the config's table_points)")->check(CLI::Range(2, 100000));
  c.nlp->add_option("--format", k.a.format, "also write the tables as: csv (always), mat (one file, the paper's layout)")
      ->check(CLI::IsMember({"csv", "mat"}));
  c.nlp->add_option("--processes", k.a.nlp.processes, "worker processes (0 = one per core; MUMPS is not thread-safe)")
      ->check(k.threads);
  k.time_limit(c.nlp, k.a.time_limit, " in all; points not started are not solved");

  c.check = app.add_subcommand("paper-check", "The paper's own (sampling) verification of a table's grid points");
  k.config(c.check);
  k.table(c.check);
  c.check->add_option("--target", k.a.target, "target speed w*, rad/s (default: the target the table carries)");
  c.check->add_option("--json", k.a.json_path, "write the result as JSON");

}

/// compare, markov and robustness: the studies of several tables or scales.
void add_study_commands(CLI::App& app, const OptionKit& k, Commands& c) {
  c.compare = app.add_subcommand("compare", "Engine vs the paper's NLP on the same measure");
  k.config(c.compare);
  c.compare->add_option("--json", k.a.json_path, "write the comparison as JSON");
  c.compare->add_option("--runs", k.a.compare.simulate.runs, "Monte Carlo runs")->check(k.non_negative);
  c.compare->add_option("--steps", k.a.compare.simulate.steps, "steps per run")->check(k.non_negative);
  c.compare->add_option("--seed", k.a.compare.simulate.seed, "Monte Carlo seed")->check(k.seed);
  c.compare->add_option("--table", k.a.extra_table, "a third table to compare (.csv, .json, .mat)")->check(CLI::ExistingFile);
  c.compare->add_option("--threads", k.a.compare.threads, "threads (0 = all cores)")->check(k.threads);
  c.compare->add_option("--markov-bins", k.a.compare.markov_bins,
                          "bins of the proved fall-rate bounds (interval Markov chain; 0 = none)")->check(CLI::Range(0, 100000));
  k.time_limit(c.compare, k.a.compare.time_limit, " in all; what was not finished is unknown: not certified, not solved, not run");

  c.markov = app.add_subcommand("markov", "Proved bounds on the fall rate from an interval Markov chain");
  k.config(c.markov);
  k.table(c.markov);
  c.markov->add_option("--target", k.a.target, "target speed, rad/s (the goal set; .mat: the column)");
  c.markov->add_option("--bins", k.a.bins, "true-speed bins (default 2000)");
  c.markov->add_option("--scale", k.a.scale, "multiply every half-width of D by this (default 1)");
  c.markov->add_option("--distribution", k.a.distribution, "paper (dl once per run) or uniform (every error every step)");
  c.markov->add_option("--threads", k.a.markov.threads, "threads (0 = all cores)")->check(k.threads);
  c.markov->add_option("--transitions", k.a.transitions,
                       "linear (default: the next speed's law between two sums of uniforms) or boxes (each sub-box's mass on its range)");
  c.markov->add_option("--linear-speed-pieces", k.a.markov.linear_speed_pieces, "linear: pieces of dw per bin, halved up to 3 times where the command moves (default 8)");
  c.markov->add_option("--linear-angle-pieces", k.a.markov.linear_angle_pieces, "linear: pieces of dphi (default 6)");
  c.markov->add_option("--linear-push-pieces", k.a.markov.linear_push_pieces, "linear: pieces of dp (default 1)");
  c.markov->add_option("--speed-pieces", k.a.markov.speed_error_pieces, "pieces of the speed error dw per bin (default 8)");
  c.markov->add_option("--angle-pieces", k.a.markov.angle_error_pieces, "pieces of the angle error dphi (default 6)");
  c.markov->add_option("--leg-pieces", k.a.markov.leg_pieces, "leg-length strata (paper) or pieces (uniform) (default 6)");
  c.markov->add_option("--push-pieces", k.a.markov.push_error_pieces, "grid of the push-off error dp (default 12)");
  c.markov->add_option("--refine-depth", k.a.markov.refine_depth, "halvings of undecided sub-boxes (default 3)");
  c.markov->add_option("--refine-ratio", k.a.markov.refine_ratio,
                       "paper: split the leg-length stratum that widens the bounds on the mean steps to a fall most "
                       "while they are finite and further apart than this factor (default 8; 0: never)");
  c.markov->add_option("--max-leg-pieces", k.a.markov.max_leg_pieces, "paper: at most this many strata after splitting (default 24)");
  c.markov->add_option("--json", k.a.json_path, "write the bounds as JSON");
  k.time_limit(c.markov, k.a.markov.time_limit,
               "; an unfinished chain has unknown bounds, exit 1; a splitting of the strata cut short keeps the strata done, exit 0");

  c.robust = app.add_subcommand(
      "robustness", "Fall-rate bounds against the disturbance scale, and the largest certified scale per target");
  k.config(c.robust);
  c.robust->add_option("tables", k.a.tables, "controller tables (.csv, .json, .mat)")->required()->check(CLI::ExistingFile);
  c.robust->add_option("--scales", k.a.scales, "LO:HI:N scales of D (default 1:3:21)");
  c.robust->add_option("--bins", k.a.robust_bins, "true-speed bins of each chain (default 500)");
  c.robust->add_option("--distribution", k.a.distribution, "paper or uniform");
  c.robust->add_option("--transitions", k.a.transitions, "linear (default) or boxes");
  c.robust->add_option("--target", k.a.targets, "targets of the largest certified scale (default: the config's)");
  c.robust->add_option("--out", k.a.robust_out, "write the certified controller at each largest scale here (.csv)");
  c.robust->add_option("--json", k.a.json_path, "write the curves as JSON");
  k.time_limit(c.robust, k.a.time_limit, " in all; unfinished points have unknown bounds and targets an unknown scale");

}

/// The help's types and defaults of the options read as text and parsed later
/// (CLI11 would show TEXT, and limits --steps' 0 for "none").
void describe_types(const Commands& c) {
  const auto set = [](CLI::App* cmd, const std::string& name, const std::string& type, const char* shown = nullptr) {
    CLI::Option* o = cmd->get_option(name);
    o->type_name(type);
    if (shown) o->default_str(shown);
  };
  const std::string bins = "INT in [1 - " + std::to_string(MarkovOptions::kMaxBins) + "]";
  for (CLI::App* cmd : {c.markov, c.robust}) {
    set(cmd, "--bins", bins);
    set(cmd, "--distribution", "{paper,uniform}");
    set(cmd, "--transitions", "{linear,boxes}");
  }
  set(c.markov, "--scale", "FLOAT");
  set(c.robust, "--scales", "LO:HI:N");
  c.robust->get_option("tables")->default_str("");
  set(c.design, "--max-steps", "{K,none}");
  set(c.family, "--max-steps", "{K,none}");
  set(c.family, "--targets", "LO:HI:N");
  set(c.limits, "--steps", "INT", "none");
  for (CLI::App* cmd : {c.design, c.limits, c.robust}) set(cmd, "--target", "FLOAT ...", "");  // the config's
}

/// False (after saying so on stderr) if argv[1] names no command.
bool known_command(const CLI::App& app, int argc, char** argv) {
  if (argc < 2 || argv[1][0] == '-') return true;
  std::string names;
  bool known = false;
  for (const CLI::App* cmd : app.get_subcommands([](const CLI::App*) { return true; })) {
    known = known || cmd->get_name() == argv[1];
    names += (names.empty() ? "" : ", ") + cmd->get_name();
  }
  if (!known) std::cerr << "ipwalk: error: unknown command '" << argv[1] << "' (commands: " << names << ")\n";
  return known;
}

/// "unknown option '--max-step' (did you mean '--max-steps'?)" for the first
/// argument of the command that is no option of it; empty if every one is.
std::string unknown_option(const CLI::App& app, int argc, char** argv) {
  if (argc < 2) return "";
  const CLI::App* cmd = argv[1][0] == '-' ? &app : nullptr;  // ipwalk --verison: the top level's options
  for (const CLI::App* c : app.get_subcommands([](const CLI::App*) { return true; })) {
    if (c->get_name() == argv[1]) cmd = c;
  }
  if (!cmd) return "";
  std::vector<std::string> names;
  for (const CLI::Option* o : cmd->get_options()) {
    for (const std::string& l : o->get_lnames()) names.push_back("--" + l);
    for (const std::string& n : o->get_snames()) names.push_back("-" + n);
  }
  for (int i = cmd == &app ? 1 : 2; i < argc; ++i) {
    const std::string arg = argv[i], name = arg.substr(0, arg.find('='));
    if (name.size() < 2 || name[0] != '-' || parse_finite(name) || std::find(names.begin(), names.end(), name) != names.end())
      continue;  // a value (-3 included) or a known option
    const std::optional<std::string> near = nearest(name, names, std::max<std::size_t>(2, name.size() / 3));
    const std::string command = cmd == &app ? "ipwalk" : "ipwalk " + cmd->get_name();
    return (cmd == &app ? "" : cmd->get_name() + ": ") + "unknown option '" + name + "'" +
           (near ? " (did you mean '" + *near + "'?)" : " (`" + command + " --help` lists them)");
  }
  return "";
}

/// The parsed command run: its exit code (2 for bad input, 3 for an internal error).
int run_command(const Commands& c, Args& a) {
  try {
    if (c.plot->parsed()) return run_plot(*c.plot);  // needs no config
    if (!a.json_path.empty()) check_output_file(a.json_path, "--json");
    const Config config = load_config(a.config_path);
    for (const std::string& w : implausible_values(config)) std::cerr << "ipwalk: warning: " << a.config_path << ": " << w << "\n";
    TerminalProgress terminal;
    a.terminal = &terminal;
    a.verify.progress = a.markov.progress = a.nlp.progress = a.compare.progress = a.simulate.progress =
        terminal.report();
    if (c.verify->parsed()) return run_verify(config, a);
    if (c.simulate->parsed()) return run_simulate(config, a);
    // Each command its own default folder: nothing overwrites another's files.
    if (a.out_dir.empty()) a.out_dir = c.family->parsed() ? "results-family" : c.nlp->parsed() ? "results-nlp" : "results";
    if (c.design->parsed()) return run_design(config, a);
    if (c.limits->parsed()) return run_limits(config, a);
    if (c.family->parsed()) return run_family(config, a);
    if (c.nlp->parsed()) return run_nlp(config, a);
    if (c.check->parsed()) return run_paper_check(config, a);
    if (c.compare->parsed()) return run_compare(config, a);
    if (c.markov->parsed()) return run_markov(config, a);
    if (c.robust->parsed()) return run_robustness(config, a);
  } catch (const InputError& e) {
    std::cerr << "ipwalk: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "ipwalk: internal error: " << e.what() << "\n";
    return 3;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ipwalk: certified robust speed controllers for inverted-pendulum walking", "ipwalk"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("ipwalk ") + ipwalk::version);
  app.option_defaults()->always_capture_default();
  Args a;
  const OptionKit kit{a};
  Commands commands;
  add_table_commands(app, kit, commands);
  add_design_commands(app, kit, commands);
  commands.plot = add_plot_command(app);  // tools/plot_command.cpp
  add_study_commands(app, kit, commands);
  describe_types(commands);
  app.set_help_all_flag("--help-all", "Print the help of every command and exit (the man page's text)");
  if (!known_command(app, argc, argv)) return 2;
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // Every usage error: exit 2, like every other bad input.
    // An option CLI11 did not expect, or one given instead of a command (ipwalk --verison).
    const bool unexpected = dynamic_cast<const CLI::ExtrasError*>(&e) || (argc >= 2 && argv[1][0] == '-');
    const std::string unknown = unexpected ? unknown_option(app, argc, argv) : "";
    std::cerr << "ipwalk: error: " << (unknown.empty() ? std::string(e.what()) : unknown) << "\n";
    if (argc < 2) std::cerr << "  try: ipwalk --help\n";
    return 2;
  }
  return run_command(commands, a);
}
