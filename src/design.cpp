#include "ipwalk/design.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/io.hpp"
#include "ipwalk/refine.hpp"

namespace ipwalk {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

std::string controller_name(const Config& config, double target) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s-w%.3f", config.name.c_str(), target);
  return buf;
}

ControllerTable make_table(const std::vector<double>& nodes, const std::vector<Control<double>>& controls) {
  std::vector<double> p, phi;
  for (const auto& u : controls) {
    p.push_back(u.push_off);
    phi.push_back(u.step_angle);
  }
  return ControllerTable(nodes, p, phi, "designed table");
}

/// A cell the design must still fix: not proved fall-free, not viable, or
/// (once everything is safe) not proved to reach the goal set.
bool trouble(const VerifyReport& r, const CellResult& c) {
  if (c.status != CellStatus::safe || !c.viable) return true;
  return r.certified && !c.steps_to_goal;
}

/// Measured-speed windows in which the table's controls decide a trouble
/// cell: [lo - dw, hi + dw].
std::vector<std::array<double, 2>> trouble_windows(const VerifyReport& r, double dw) {
  std::vector<std::array<double, 2>> windows;
  for (const CellResult& c : r.cells) {
    if (!trouble(r, c)) continue;
    const double lo = c.lo - dw, hi = c.hi + dw;
    if (!windows.empty() && lo <= windows.back()[1]) {
      windows.back()[1] = std::max(windows.back()[1], hi);
    } else {
      windows.push_back({lo, hi});
    }
  }
  return windows;
}

bool node_touches(const std::vector<double>& nodes, std::size_t k, const std::vector<std::array<double, 2>>& windows) {
  const double lo = k == 0 ? -1e300 : nodes[k - 1], hi = k + 1 == nodes.size() ? 1e300 : nodes[k + 1];
  return std::any_of(windows.begin(), windows.end(), [&](const auto& w) { return w[0] < hi && w[1] > lo; });
}

/// What the design wants, in order: certified, then every speed proved to
/// reach the goal, then fewer trouble cells, then fewer worst-case steps,
/// then a narrower goal set.
bool better_certificate(const VerifyReport& a, const VerifyReport& b) {
  if (a.certified != b.certified) return a.certified;
  const bool arrives_a = a.max_steps_to_goal.has_value(), arrives_b = b.max_steps_to_goal.has_value();
  if (arrives_a != arrives_b) return arrives_a;
  const auto count = [](const VerifyReport& r) {
    return std::count_if(r.cells.begin(), r.cells.end(), [&](const CellResult& c) { return trouble(r, c); });
  };
  if (count(a) != count(b)) return count(a) < count(b);
  if (arrives_a && *a.max_steps_to_goal != *b.max_steps_to_goal) return *a.max_steps_to_goal < *b.max_steps_to_goal;
  const auto width = [](const VerifyReport& r) { return r.goal_set ? (*r.goal_set)[1] - (*r.goal_set)[0] : 1e300; };
  return width(a) < width(b);
}

bool done(const VerifyReport& r) { return r.certified && r.max_steps_to_goal.has_value(); }

std::string why_not(const VerifyReport& r) {
  std::size_t fails = 0, unknown = 0, not_viable = 0;
  for (const CellResult& c : r.cells) {
    fails += c.status == CellStatus::fails;
    unknown += c.status == CellStatus::unknown;
    not_viable += c.status == CellStatus::safe && !c.viable;
  }
  char buf[256];
  std::snprintf(buf, sizeof buf, "%zu cells refuted, %zu unproved, %zu fall-free but not viable (of %zu)", fails, unknown,
                not_viable, r.cells.size());
  return buf;
}

}  // namespace

std::string c_symbol(const std::string& name) {
  std::string s;
  for (char ch : name) s += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) s = "ipwalk_" + s;
  return s;
}

DesignReport design(const Config& config, const std::vector<double>& targets_in, const DesignOptions& options,
                    const Progress& progress) {
  const auto start = Clock::now();
  const auto say = [&](const std::string& message) {
    if (progress) progress(message);
  };
  const std::vector<double> targets = targets_in.empty() ? config.targets : targets_in;
  for (double t : targets) {
    if (!(t >= 0.0 && t <= config.limits.speed_max)) {
      throw InputError("design: target " + std::to_string(t) + " is outside [0, speed_max = " +
                       std::to_string(config.limits.speed_max) + "]");
    }
  }
  const int points = options.points.value_or(config.table_points);
  if (points < 2) throw InputError("design: --points must be at least 2, got " + std::to_string(points));
  VerifyOptions verify_options = options.verify;
  verify_options.threads = options.threads;
  if (verify_options.cells <= 0) verify_options.cells = config.verify_cells;
  // Intermediate rounds only need the proof; the counterexample search runs
  // once, on the table that leaves design() uncertified, if any.
  VerifyOptions round_options = verify_options;
  round_options.search = false;

  DesignReport report;
  say("engine: transitions for " + std::to_string(config.engine.speed_cells) + " speed cells x " +
      std::to_string(config.engine.push_off_steps) + " x " + std::to_string(config.engine.step_angle_steps) + " controls");
  const WalkerModel model(config, config.engine.speed_cells, config.engine.push_off_steps, config.engine.step_angle_steps);
  const TransitionTable transitions = compute_transitions(model, options.threads);
  report.transition_seconds = since(start);

  for (double target : targets) {
    const auto target_start = Clock::now();
    std::vector<double> nodes = evenly_spaced(config.limits.speed_max, points);
    std::optional<DesignedController> best;
    std::string engine_note;
    int stalled = 0;  // rounds in a row without a better certificate
    for (int round = 0; round <= options.max_rounds; ++round) {
      const EngineDesign engine = extract_controller(model, transitions, target, nodes, options.threads);
      // Where the engine finds no goal set or leaves measured speeds without
      // a robust control, the table cannot be certified by adding nodes.
      const bool engine_cannot =
          !engine.goal || std::any_of(engine.viable.begin(), engine.viable.end(), [](bool v) { return !v; });
      if (engine_cannot && round == 0) {
        engine_note = !engine.goal ? "the engine finds no robust invariant goal set around the target"
                                   : "the engine finds speeds from which no control stays robustly safe";
      }
      std::vector<Control<double>> controls = engine.node_controls;
      // One byte per node, not vector<bool>: the refinement writes its
      // entries from several threads, and vector<bool> packs them into shared words.
      std::vector<char> refined(nodes.size(), 0);
      if (options.refine) {
        detail::parallel_for(nodes.size(), options.threads, [&](std::size_t k) {
          const auto& b = engine.node_boxes[k];
          if (engine.node_steps[k] < 0) return;
          const Control<double> r = refine_node(config, nodes[k], target, controls[k], {b[0], b[1], b[2], b[3]});
          refined[k] = r.push_off != controls[k].push_off || r.step_angle != controls[k].step_angle;
          controls[k] = r;
        });
      }
      ControllerTable table = make_table(nodes, controls);
      VerifyReport cert = verify(config, table, target, round_options);
      if (!done(cert) && options.refine) {
        // Fall back, per node, to the engine's control where trouble lies;
        // keep whichever table has the better certificate.
        const auto windows = trouble_windows(cert, config.disturbance.speed);
        std::vector<Control<double>> fallback = controls;
        std::vector<char> still_refined = refined;
        bool changed = false;
        for (std::size_t k = 0; k < nodes.size(); ++k) {
          if (refined[k] && node_touches(nodes, k, windows)) {
            fallback[k] = engine.node_controls[k];
            still_refined[k] = 0;
            changed = true;
          }
        }
        if (changed) {
          ControllerTable other = make_table(nodes, fallback);
          VerifyReport other_cert = verify(config, other, target, round_options);
          if (better_certificate(other_cert, cert)) {
            table = std::move(other);
            cert = std::move(other_cert);
            refined = still_refined;
          }
        }
      }
      DesignedController candidate{controller_name(config, target), target, table, cert, points, 0, 0, "", 0.0};
      candidate.inserted_points = static_cast<int>(nodes.size()) - points;
      candidate.refined_nodes = static_cast<int>(std::count(refined.begin(), refined.end(), 1));
      const bool improved = !best || better_certificate(cert, best->certificate);
      if (improved) best = candidate;
      stalled = improved ? 0 : stalled + 1;
      say(candidate.name + ": round " + std::to_string(round) + ", " + std::to_string(nodes.size()) + " nodes, " +
          (cert.certified ? std::string(done(cert) ? "certified" : "certified, some speeds not proved to arrive")
                          : why_not(cert)));
      // Stop when certified, after two rounds without improvement, where the
      // engine itself holds nothing (more nodes will not help), or at the
      // node budget.
      if (done(cert) || stalled >= 2 || engine_cannot) break;
      // Add nodes where the controller bends: the midpoint of every segment
      // that decides a trouble cell.
      const auto windows = trouble_windows(cert, config.disturbance.speed);
      std::vector<double> added;
      const double min_gap = config.limits.speed_max / (8.0 * config.engine.speed_cells);
      for (std::size_t k = 0; k + 1 < nodes.size(); ++k) {
        const double a = nodes[k], b = nodes[k + 1];
        if (b - a < 2 * min_gap) continue;
        if (std::any_of(windows.begin(), windows.end(), [&](const auto& w) { return w[0] < b && w[1] > a; }))
          added.push_back(0.5 * (a + b));
      }
      if (added.empty() || nodes.size() + added.size() > static_cast<std::size_t>(options.max_points)) break;
      nodes.insert(nodes.end(), added.begin(), added.end());
      std::sort(nodes.begin(), nodes.end());
    }
    DesignedController result = *best;
    if (!result.certificate.certified) {
      result.certificate = verify(config, result.table, target, verify_options);  // with counterexamples
      result.note = "not certified: " + why_not(result.certificate) + (engine_note.empty() ? "" : "; " + engine_note);
    }
    result.seconds = since(target_start);
    report.controllers.push_back(std::move(result));
  }
  report.seconds = since(start);
  return report;
}

nlohmann::json summary_json(const DesignedController& c) {
  const auto range = [](const std::optional<Range>& r) { return r ? nlohmann::json(*r) : nlohmann::json(); };
  nlohmann::json j = {{"name", c.name},
                      {"target", c.target},
                      {"certified", c.certificate.certified},
                      {"goal_set", range(c.certificate.goal_set)},
                      {"max_steps_to_goal",
                       c.certificate.max_steps_to_goal ? nlohmann::json(*c.certificate.max_steps_to_goal) : nlohmann::json()},
                      {"table", table_to_json(c.table)},
                      {"nodes", c.table.size()},
                      {"inserted_nodes", c.inserted_points},
                      {"refined_nodes", c.refined_nodes},
                      {"seconds", c.seconds}};
  if (!c.note.empty()) j["note"] = c.note;
  return j;
}

nlohmann::json to_json(const DesignedController& c, const Config& config) {
  const VerifyReport& r = c.certificate;
  nlohmann::json steps = nlohmann::json::array();
  for (double node : c.table.speeds()) {
    // The worst case over the true-speed cells at the node's speed.
    std::optional<int> worst;
    bool none = false;
    for (const CellResult& cell : r.cells) {
      if (node < cell.lo || node > cell.hi) continue;
      if (!cell.steps_to_goal) none = true;
      else worst = std::max(worst.value_or(0), *cell.steps_to_goal);
    }
    steps.push_back(none || !worst ? nlohmann::json() : nlohmann::json(*worst));
  }
  nlohmann::json j = table_to_json(c.table);
  j["name"] = c.name;
  j["target"] = c.target;
  j["config"] = to_json(config);
  j["certificate"] = {{"certified", r.certified},
                      {"method", "outward-rounded interval arithmetic over every true speed of [0, speed_max] and "
                                 "every disturbance of the closed box D, including interpolation and clamping"},
                      {"cells", r.cells.size()},
                      {"disturbance", to_json(r.disturbance)},
                      {"goal_set", r.goal_set ? nlohmann::json(*r.goal_set) : nlohmann::json()},
                      {"viable_set", r.viable_set},
                      {"max_steps_to_goal", r.max_steps_to_goal ? nlohmann::json(*r.max_steps_to_goal) : nlohmann::json()},
                      {"steps_to_goal_per_node", steps},
                      {"safe_fraction", r.safe_fraction},
                      {"fails_fraction", r.fails_fraction},
                      {"unknown_fraction", r.unknown_fraction}};
  if (!c.note.empty()) j["note"] = c.note;
  return j;
}

}  // namespace ipwalk
