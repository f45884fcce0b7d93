#include "ipwalk/design.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <set>
#include <tuple>

#include "ipwalk/detail/io_text.hpp"
#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/extract.hpp"
#include "ipwalk/io.hpp"

namespace ipwalk {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

std::string controller_name(const Config& config, double target, int digits = 3) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%s-w%.*f", config.name.c_str(), digits, target);
  return buf;
}

/// Distinct names (the file stems): as many digits of the target as that takes.
void name_uniquely(const Config& config, std::vector<DesignedController>& controllers) {
  for (int digits = 3; digits <= 17; ++digits) {
    std::set<std::string> names;
    for (DesignedController& c : controllers) names.insert(c.name = controller_name(config, c.target, digits));
    if (names.size() == controllers.size()) return;
  }
  throw InputError("design: a target is given twice (every controller needs its own file name)");
}

std::string fixed(double x, int digits = 3) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, x);
  return buf;
}

/// What the design wants of a certificate: certified, every speed proved to
/// arrive, within the asked number of steps.
bool meets(const VerifyReport& r, std::optional<int> max_steps) {
  return r.certified && r.max_steps_to_goal && (!max_steps || *r.max_steps_to_goal <= *max_steps);
}

double width_of(const Range& r) { return r[1] - r[0]; }

/// Front options whose levels stop at `max_steps` (if any): a goal of more
/// steps is of no use to a design within them, so it need not be grown.
FrontOptions within_steps(FrontOptions fo, std::optional<int> max_steps) {
  if (max_steps) fo.max_steps = std::min(fo.max_steps, *max_steps);
  return fo;
}

/// The smallest goal of the front (in `measure`) within the asked steps, its
/// size pushed down by bisection against the next smaller front point.
std::optional<GoalChoice> choose(const WindowModel& model, double target, const std::vector<FrontPoint>& front,
                                 const Range& narrowest, std::optional<int> max_steps, const FrontOptions& fo,
                                 GoalMeasure measure) {
  // front: steps ascending, sizes descending.
  const auto fits = [&](const FrontPoint& p) { return !max_steps || p.max_steps <= *max_steps; };
  auto it = std::find_if(front.rbegin(), front.rend(), fits);  // the smallest that fits
  if (it == front.rend()) return std::nullopt;
  GoalChoice best{it->goal_set, it->max_steps};
  const auto size = [&](const Range& g) { return measure_of(g, target, measure); };
  // The next smaller point of the front needs more steps; below the
  // smallest invariant goal nothing is invariant.
  double fails = it != front.rbegin() ? size((it - 1)->goal_set) : size(narrowest);
  const FrontOptions within = within_steps(fo, max_steps);
  for (int i = 0; i < 4; ++i) {
    const double s = 0.5 * (fails + size(best.goal));
    const std::optional<GoalChoice> g = best_goal_of(model, target, s, measure, within);
    if (g && (!max_steps || g->steps <= *max_steps)) best = *g;
    else fails = s;
  }
  return best;
}

/// The steady state's first step (the design's Monte Carlo of the speed walked at).
constexpr int kSteadyFrom = 100;

/// The time limit has passed: what is left undone is unknown.
bool past(const VerifyOptions& o) { return Clock::now() > o.deadline; }

/// A design's trial certificates: verified without counterexample search.
VerifyOptions without_search(VerifyOptions o) {
  o.search = false;
  return o;
}

/// The most table nodes a design may use.
int max_nodes_of(const Config& config, const DesignOptions& options) {
  return options.max_nodes.value_or(config.engine.max_nodes);
}

/// The certified front points (`--certify-front`): each goal of the front
/// built into a table and verified without counterexample search. False if
/// the time limit stopped it before a point (once a point is started, the
/// design goes on after it, as far as the next check).
bool certify_front(const Config& config, const WindowModel& model, const FrontOptions& fo, double target,
                   int max_nodes, const SlopeLimits& slopes, const VerifyOptions& verify_options,
                   std::vector<FrontPoint>& front) {
  const VerifyOptions quick = without_search(verify_options);
  for (FrontPoint& p : front) {
    if (past(verify_options)) return false;
    const DesignedController c = certify_goal(config, model, fo, target, p.goal_set, true, max_nodes, quick, slopes);
    p.certified = c.table && c.certificate.certified;
    if (p.certified) {
      p.certified_goal_set = c.certificate.goal_set;
      p.certified_max_steps = c.certificate.max_steps_to_goal;
    }
  }
  return true;
}

/// What a certificate teaches: how far inside the asked goal the certified
/// goal set lies (half a verifier cell of slack), raised in the synthesis'
/// entry inset where it is at least a quarter cell more. True if it was.
bool learn_entry_inset(const DesignedController& c, const Range& asked, double cell, std::array<double, 2>& inset) {
  if (!c.table || !c.certificate.certified || !c.certificate.goal_set) return false;
  const Range& found = *c.certificate.goal_set;
  const std::array<double, 2> gap = {found[0] - asked[0] + 0.5 * cell, asked[1] - found[1] + 0.5 * cell};
  bool learned = false;
  for (std::size_t e = 0; e < 2; ++e) {
    if (gap[e] > inset[e] + 0.25 * cell) {
      inset[e] = gap[e];
      learned = true;
    }
  }
  return learned;
}

/// Tables built for `goal` and certified (no counterexample search), up to
/// 1 + options.attempts times: after each, what its certificate taught goes
/// into the entry inset and the goal is re-chosen (the same width if it
/// taught something, else a little wider). The best table found, ranked:
/// a table, certified and arriving, then fewer steps, then narrower.
std::optional<DesignedController> certify_attempts(const Config& config, const WindowModel& model,
                                                   const FrontOptions& fo, double target, std::optional<GoalChoice> goal,
                                                   const DesignedController& engine, const DesignOptions& options,
                                                   const VerifyOptions& verify_options) {
  const int max_nodes = max_nodes_of(config, options);
  const VerifyOptions quick = without_search(verify_options);
  const GoalMeasure measure = options.objective;
  const auto rank = [&](const DesignedController& x) {
    const VerifyReport& r = x.certificate;
    return std::make_tuple(!x.table, !(r.certified && r.max_steps_to_goal), r.max_steps_to_goal.value_or(1 << 20),
                           r.goal_set ? measure_of(*r.goal_set, target, measure) : 1e300,
                           r.goal_set ? width_of(*r.goal_set) : 1e300);
  };
  std::optional<DesignedController> best;
  FrontOptions entering = fo;
  for (int attempt = 0; attempt <= options.attempts && goal; ++attempt) {
    if (attempt > 0 && past(verify_options)) break;  // keep the best so far
    DesignedController c =
        certify_goal(config, model, entering, target, goal->goal, true, max_nodes, quick, options.max_slope);
    c.name = engine.name;
    c.max_steps = engine.max_steps;
    c.narrowest = engine.narrowest;
    c.front = engine.front;
    c.attempts = attempt;
    if (c.note.empty()) c.note = engine.note;
    const bool good = c.table && meets(c.certificate, options.max_steps);
    if (c.table && (!best || rank(c) < rank(*best))) best = c;
    if (good) break;
    const double cell = config.limits.speed_max / verify_options.cells;
    const bool learned = learn_entry_inset(c, goal->goal, cell, entering.synthesis.entry_inset);
    double size = measure_of(goal->goal, target, measure) * (learned ? 1.0 : 1.03);
    goal.reset();
    const FrontOptions within = within_steps(entering, options.max_steps);
    for (int widen = 0; widen < 8 && !goal; ++widen, size *= 1.03) {
      const std::optional<GoalChoice> g = best_goal_of(model, target, size, measure, within);
      if (g && (!options.max_steps || g->steps <= *options.max_steps)) goal = g;
    }
  }
  return best;
}

/// Why a table that was built does not meet what was asked ("" if it does).
std::string shortfall(const VerifyReport& r, std::optional<int> max_steps) {
  if (meets(r, max_steps)) return "";
  if (!r.certified) {
    return "not certified: " + fixed(100.0 * r.fails_fraction, 1) + " % of the speeds refuted, " +
           fixed(100.0 * r.unknown_fraction, 1) + " % unproved";
  }
  if (!r.max_steps_to_goal) return "certified, but some speeds are not proved to reach the goal set";
  return "certified within " + std::to_string(*r.max_steps_to_goal) + " worst-case steps, not the " +
         std::to_string(*max_steps) + " asked";
}

/// One target: the engine's narrowest invariant goal and its width-steps
/// front, the goal chosen within the asked steps, tables certified for it
/// (certify_attempts), and the best one's full certificate.
DesignedController design_target(const Config& config, const WindowModel& model, double target,
                                 const DesignOptions& options, const VerifyOptions& verify_options) {
  const auto start = Clock::now();
  DesignedController out;
  out.name = controller_name(config, target);
  out.target = target;
  out.max_steps = options.max_steps;
  const FrontOptions fo = design_front_options(config, design_resolution(config), verify_options);
  // The time limit is checked between the engine's stages: past it, what is
  // left undone is unknown (no table, or the best certified one so far).
  const auto stop = [&](DesignedController& c, const std::string& note, bool timed_out) {
    c.note = note;
    c.timed_out = timed_out;
    c.seconds = since(start);
    return c;
  };
  const int max_nodes = max_nodes_of(config, options);
  const char* const late_note = "time limit reached during the design";
  out.narrowest = narrowest_invariant_goal(model, target, fo, options.objective);
  if (past(verify_options)) return stop(out, late_note, true);
  if (!out.narrowest) return stop(out, "the design engine finds no invariant goal set around the target", false);
  for (const GoalChoice& g : goal_front(model, target, *out.narrowest, options.excesses, fo, options.objective)) {
    FrontPoint& p = out.front.emplace_back();
    p.max_steps = g.steps;
    p.goal_set = g.goal;
    p.width = width_of(g.goal);
    p.radius = measure_of(g.goal, target, GoalMeasure::radius);
  }
  if (past(verify_options)) return stop(out, late_note, true);
  if (options.certify_front && !certify_front(config, model, fo, target, max_nodes, options.max_slope, verify_options, out.front)) {
    return stop(out, late_note, true);
  }
  std::optional<GoalChoice> goal =
      choose(model, target, out.front, *out.narrowest, options.max_steps, fo, options.objective);
  if (!goal && !out.front.empty()) {
    // Nothing within the asked steps: the fewest steps the engine found.
    goal = GoalChoice{out.front.front().goal_set, out.front.front().max_steps};
    out.note = "no goal set found within " + std::to_string(*options.max_steps) + " worst-case steps; the fewest are " +
               std::to_string(goal->steps);
  }
  if (!goal) return stop(out, "the design engine finds no goal set that every speed enters", false);
  std::optional<DesignedController> best =
      certify_attempts(config, model, fo, target, goal, out, options, verify_options);
  if (!best && past(verify_options)) return stop(out, late_note, true);
  if (!best) {
    return stop(out,
                options.max_slope.any()
                    ? "no table within the slope limits (and " + std::to_string(max_nodes) + " nodes)"
                    : "no table within " + std::to_string(max_nodes) + " nodes",
                false);
  }
  DesignedController result = std::move(*best);
  if (!result.certificate.certified) {
    result.certificate = verify(config, *result.table, target, verify_options);  // with counterexamples
  }
  if (result.note.empty()) result.note = shortfall(result.certificate, options.max_steps);
  result.timed_out = result.timed_out || result.certificate.timed_out;
  result.seconds = since(start);
  return result;
}

/// What only the kept design needs: the speed it walks at (Monte Carlo) and
/// its float table's certificate.
void finish_kept(const Config& config, const DesignOptions& options, const VerifyOptions& verify_options,
                 DesignedController& c) {
  const auto start = Clock::now();
  if (c.certified() && options.steady_runs > 0 && options.steady_steps > kSteadyFrom) {
    SimulateOptions mc;
    mc.runs = options.steady_runs;
    mc.steps = options.steady_steps;
    mc.threads = 1;  // one target per thread
    c.steady = steady_speed(config, *c.table, mc, kSteadyFrom);
  }
  if (c.certified() && options.float_table) {
    c.float_table = c.table->in_binary32();
    c.float_certificate = verify(config, *c.float_table, c.target, verify_options);
  }
  c.seconds += since(start);
}

}  // namespace

EngineResolution design_resolution(const Config& config) { return {config.engine.measured_pieces, 0.03}; }

EngineResolution fine_resolution(const Config& config) { return {4 * config.engine.measured_pieces, 0.01}; }

WindowModel design_model(const Config& config, const EngineResolution& resolution, double safe_scale) {
  // Slack for what the engine cannot see: the blends between commands and
  // extremes of D away from its corners.
  const double slack = resolution.slack_share * config.disturbance.push_off + 5e-4;
  return WindowModel(config, config.engine.step_angle_steps, DesignMargins{slack, slack, safe_scale});
}

FrontOptions design_front_options(const Config& config, const EngineResolution& resolution, const VerifyOptions& verify) {
  FrontOptions fo;
  const double dw = config.disturbance.speed;
  fo.synthesis.piece_width = dw > 0.0 ? dw / resolution.measured_pieces : 0.0;
  // Speeds outside the goal land this far inside their target: the verifier's
  // cells there are this wide.
  const int cells = verify.cells > 0 ? verify.cells : config.verify_cells;
  fo.synthesis.ring_margin = 1.5 * config.limits.speed_max / cells;
  fo.synthesis.goal_margin = 0.0;
  return fo;
}

DesignedController certify_goal(const Config& config, const WindowModel& model, const FrontOptions& front,
                                double target, const Range& goal, bool arrive, int max_nodes,
                                const VerifyOptions& verify_options, const SlopeLimits& slopes) {
  const auto start = Clock::now();
  DesignedController c;
  c.name = controller_name(config, target);
  c.target = target;
  c.designed_goal = goal;
  SynthesisOptions so = front.synthesis;
  so.max_steps = front.max_steps;
  const Synthesis synthesis(model, goal, so);
  const LevelSets levels = synthesis.levels();
  c.designed_steps = levels.steps().value_or(-1);
  // Without arrival the speeds just outside the goal must still step into it
  // (a ring on each side, wider than the verifier's cells), or the goal set
  // the verifier finds leaks through them.
  const double cell = config.limits.speed_max / std::max(1, verify_options.cells);
  const bool ringed = levels.sets.size() >= 2 && (levels.sets[1][0] < goal[0] - 2 * cell || goal[0] <= 0.0) &&
                      (levels.sets[1][1] > goal[1] + 2 * cell || goal[1] >= config.limits.speed_max);
  if (levels.sets.empty() || !(levels.complete || (!arrive && ringed)) || !synthesis.goal_invariant()) {
    c.note = arrive ? "the design engine's level sets do not reach every speed"
                    : "the design engine finds no ring of speeds stepping into the goal";
    c.seconds = since(start);
    return c;
  }
  ExtractOptions eo;
  eo.max_nodes = max_nodes;
  eo.attain_from = target;
  eo.slopes = slopes;
  const std::optional<ExtractedTable> table = extract_table(synthesis, levels, eo);
  if (!table || !table->slopes_kept) {
    c.note = !table ? "no table within " + std::to_string(max_nodes) + " nodes"
                    : std::string("no table within the slope limits");
    c.seconds = since(start);
    return c;
  }
  c.table = table->table;
  c.certificate = verify(config, table->table, target, verify_options);
  c.seconds = since(start);
  return c;
}

namespace {

/// The goal set's size in `measure`, or +inf when there is none.
double certified_size(const DesignedController& c, GoalMeasure measure) {
  return c.certified() && c.certificate.goal_set ? measure_of(*c.certificate.goal_set, c.target, measure)
                                                 : std::numeric_limits<double>::infinity();
}

/// design_target with the margin beyond D (DesignOptions::safe_scale), not
/// yet finished (finish_kept): models[0] keeps none, models[i] keeps scales[i - 1] (descending). A fixed
/// scale is kept if any controller keeps it; auto takes the first within the
/// cost; else the design without margin, with a note.
DesignedController choose_margin(const Config& config, const std::vector<WindowModel>& models,
                                 const std::vector<double>& scales, double target, const DesignOptions& options,
                                 const VerifyOptions& verify_options) {
  const auto with_scale = [&](std::size_t i) {
    DesignedController c = design_target(config, models[i], target, options, verify_options);
    c.safe_scale = i == 0 ? 1.0 : scales[i - 1];
    return c;
  };
  if (scales.empty()) return with_scale(0);
  if (options.safe_scale) {
    DesignedController c = with_scale(1);
    if (c.certified() || c.timed_out) return c;
    DesignedController plain = with_scale(0);
    plain.note = "no controller found fall-free under " + fixed(scales[0], 2) + " x D; designed without the margin" +
                 (plain.note.empty() ? "" : "; " + plain.note);
    return plain;
  }
  DesignedController plain = with_scale(0);
  if (!plain.certified()) return plain;
  const double budget = (1.0 + options.safe_scale_cost) * certified_size(plain, options.objective);
  for (std::size_t i = 1; i < models.size(); ++i) {
    DesignedController c = with_scale(i);
    if (c.certified() && *c.certificate.max_steps_to_goal <= *plain.certificate.max_steps_to_goal &&
        certified_size(c, options.objective) <= budget) {
      c.seconds += plain.seconds;
      return c;
    }
    plain.seconds += c.seconds;
    if (past(verify_options)) break;
  }
  return plain;
}

/// choose_margin's controller, finished (finish_kept).
DesignedController design_with_margin(const Config& config, const std::vector<WindowModel>& models,
                                      const std::vector<double>& scales, double target, const DesignOptions& options,
                                      const VerifyOptions& verify_options) {
  DesignedController c = choose_margin(config, models, scales, target, options, verify_options);
  finish_kept(config, options, verify_options, c);
  return c;
}

/// The options' checks that need no config, and the safe scales other
/// than 1 that the design tries (DesignOptions::safe_scale, safe_scales).
std::vector<double> checked_safe_scales(const DesignOptions& options) {
  if (options.max_steps && *options.max_steps < 1) {
    throw InputError("design: --max-steps must be at least 1 (or 'none'), got " + std::to_string(*options.max_steps));
  }
  if (options.max_nodes && *options.max_nodes < 4) {
    throw InputError("design: --max-nodes must be at least 4, got " + std::to_string(*options.max_nodes));
  }
  for (const auto& [name, limit] : {std::pair{"--max-slope-push-off", options.max_slope.push_off},
                                    std::pair{"--max-slope-step-angle", options.max_slope.step_angle}}) {
    if (limit && !(*limit > 0.0 && std::isfinite(*limit))) {
      throw InputError(std::string("design: ") + name + " must be a positive number, got " + detail::format_double(*limit));
    }
  }
  std::vector<double> scales = options.safe_scale ? std::vector<double>{*options.safe_scale} : options.safe_scales;
  for (double s : scales) {
    if (!(s >= 1.0 && s <= 100.0)) {
      throw InputError("design: --safe-scale must be 'auto' or lie in [1, 100], got " + detail::format_double(s));
    }
  }
  std::erase(scales, 1.0);
  return scales;
}

/// A certified controller's proved margins beyond D: the largest scale its
/// table is fall-free at (a note if below its safe scale), and its float
/// table's, at the safe scale or as far as it holds below.
void prove_margins(const Config& config, const DesignOptions& options, const VerifyOptions& verify_options,
                   DesignedController& c) {
  if (options.fall_free_scale_max > 1.0 || c.safe_scale > 1.0) {
    c.fall_free_scale = fall_free_scale(config, *c.table, verify_options,
                                        std::max(options.fall_free_scale_max, c.safe_scale), 5, c.safe_scale);
    if (*c.fall_free_scale < c.safe_scale) {
      c.note += std::string(c.note.empty() ? "" : "; ") + "designed for " + fixed(c.safe_scale, 2) +
                " x D but proved fall-free only up to " + fixed(*c.fall_free_scale, 2) + " x D" +
                (past(verify_options) ? " (the time limit stopped the proofs: unknown beyond)" : "");
    }
  }
  if (c.float_table && c.float_certificate && c.float_certificate->certified) {
    c.float_fall_free_scale = fall_free_scale(config, *c.float_table, verify_options, c.safe_scale, 4, c.safe_scale);
  }
}

}  // namespace

std::vector<double> checked_targets(const Config& config, const std::vector<double>& targets, const std::string& command) {
  const std::vector<double> out = targets.empty() ? config.targets : targets;
  for (double t : out) {
    if (!(t >= 0.0 && t <= config.limits.speed_max)) {
      throw InputError(command + ": target " + std::to_string(t) + " is outside [0, speed_max = " +
                       std::to_string(config.limits.speed_max) + "]");
    }
  }
  return out;
}

std::string c_symbol(const std::string& name) {
  std::string s;
  for (char ch : name) s += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s[0]))) s = "ipwalk_" + s;
  return s;
}

DesignReport design(const Config& config, const std::vector<double>& targets_in, const DesignOptions& options,
                    const Progress& progress) {
  const auto start = Clock::now();
  const std::vector<double> targets = checked_targets(config, targets_in, "design");
  if (std::set<double>(targets.begin(), targets.end()).size() != targets.size()) {
    throw InputError("design: a target is given twice (every controller needs its own file name)");
  }
  const std::vector<double> scales = checked_safe_scales(options);
  VerifyOptions verify_options = options.verify;
  verify_options.deadline = std::min(verify_options.deadline, Deadline(options.time_limit, "design").when());
  if (verify_options.cells <= 0) verify_options.cells = config.verify_cells;
  // The engines: without margin first, then one per safe scale tried.
  std::vector<WindowModel> models = {design_model(config, design_resolution(config))};
  for (double s : scales) models.push_back(design_model(config, design_resolution(config), s));
  DesignReport report;
  report.controllers.resize(targets.size());
  // One target per thread; each target's verification on one thread, so the
  // result does not depend on the thread count.
  verify_options.threads = 1;
  // Per target up to four jobs: the K-step radius bound for the asked K
  // (the longest, first), the design, and the proved lower bounds on the
  // width and on the radius.
  const std::size_t n = targets.size();
  std::vector<std::optional<GoalBound>> width_bounds(n), radius_bounds(n);
  std::vector<std::optional<StepsBound>> asked_bounds(n);
  std::optional<BoundOptions> bound_options = options.bound;
  if (bound_options) bound_options->deadline = std::min(bound_options->deadline, verify_options.deadline);
  // The K-step proofs at the coarse reach step: the bound is proved, a few thousandths weaker.
  BoundOptions steps_options = bound_options.value_or(BoundOptions{});
  steps_options.reach_step = 1.0 / 256;
  const bool asked_steps = options.steps_radius_bound && options.max_steps.has_value();
  const std::size_t first_design = asked_steps ? n : 0, jobs = first_design + (options.bound ? 3 * n : n);
  detail::parallel_for(jobs, options.threads, [&](std::size_t job) {
    const std::size_t k = job % n;
    if (job < first_design) {
      asked_bounds[k] = steps_radius_lower_bound(config, targets[k], *options.max_steps, steps_options);
    } else if (job < first_design + n) {
      report.controllers[k] = design_with_margin(config, models, scales, targets[k], options, verify_options);
    } else if (job < first_design + 2 * n) {
      width_bounds[k] = width_lower_bound(config, targets[k], *bound_options);
    } else {
      radius_bounds[k] = radius_lower_bound(config, targets[k], *bound_options);
    }
  });
  for (std::size_t k = 0; k < n; ++k) {
    DesignedController& c = report.controllers[k];
    c.width_bound = width_bounds[k];
    c.radius_bound = radius_bounds[k];
    if (c.certified() && asked_bounds[k] && asked_bounds[k]->steps == *c.certificate.max_steps_to_goal) {
      c.steps_radius_bound = asked_bounds[k];
    }
  }
  // The K-step bounds for each certified controller's own worst-case steps
  // where not proved above: the radius (by default) and the width (if asked).
  // And the largest scale of D each table is still proved fall-free at.
  detail::parallel_for(3 * n, options.threads, [&](std::size_t job) {
    DesignedController& c = report.controllers[job % n];
    if (!c.certified()) return;
    const int steps = *c.certificate.max_steps_to_goal;
    if (job < n) {
      prove_margins(config, options, verify_options, c);
    } else if (job < 2 * n) {
      if (options.steps_radius_bound && !c.steps_radius_bound) {
        c.steps_radius_bound = steps_radius_lower_bound(config, c.target, steps, steps_options);
      }
    } else if (options.steps_bound) {
      c.steps_bound = steps_width_lower_bound(config, c.target, steps, bound_options.value_or(BoundOptions{}));
    }
  });
  name_uniquely(config, report.controllers);
  if (progress) {
    for (const DesignedController& c : report.controllers) progress(c.name + ": " + (c.note.empty() ? "ok" : c.note));
  }
  report.seconds = since(start);
  return report;
}

namespace {

nlohmann::json range_json(const std::optional<Range>& r) { return r ? nlohmann::json(*r) : nlohmann::json(); }

/// The table's steepest slopes per rad/s of measured speed (kg m/s, rad), or null.
nlohmann::json slope_json(const DesignedController& c) {
  if (!c.table) return nullptr;
  const Control<double> s = c.table->steepest();
  return {{"push_off", s.push_off}, {"step_angle", s.step_angle}};
}

/// What the float header's own certificate proves, or null.
nlohmann::json float_json(const DesignedController& c) {
  if (!c.float_certificate) return nlohmann::json();
  const VerifyReport& r = *c.float_certificate;
  return {{"arithmetic", "float (IEEE binary32): nodes rounded to float, interpolation in float"},
          {"certified", r.certified && r.max_steps_to_goal.has_value()},
          {"goal_set", range_json(r.goal_set)},
          {"max_steps_to_goal", r.max_steps_to_goal ? nlohmann::json(*r.max_steps_to_goal) : nlohmann::json()},
          {"speed_error_with_input_rounding", r.disturbance.speed},
          {"fall_free_scale", c.float_fall_free_scale ? nlohmann::json(*c.float_fall_free_scale) : nlohmann::json()},
          {"rounding_bound", interpolation_rounding(1.0, Arithmetic::binary32)}};
}

nlohmann::json front_json(const DesignedController& c) {
  nlohmann::json front = nlohmann::json::array();
  for (const FrontPoint& p : c.front) {
    nlohmann::json point = {{"max_steps", p.max_steps}, {"goal_set", p.goal_set}, {"width", p.width},
                            {"radius", p.radius},
                            {"source", "design engine (double precision at the corners of D)"}};
    if (p.certified) {
      point["certified_goal_set"] = *p.certified_goal_set;
      point["certified_width"] = width_of(*p.certified_goal_set);
      point["certified_radius"] = measure_of(*p.certified_goal_set, c.target, GoalMeasure::radius);
      point["certified_max_steps"] = p.certified_max_steps ? nlohmann::json(*p.certified_max_steps) : nlohmann::json();
    }
    front.push_back(point);
  }
  return front;
}

/// What a robot needs beside the table, in summary_json and to_json alike:
/// the speed it walks at, the float header's certificate, the margin beyond
/// D and the table's slopes.
void add_deployment_json(const DesignedController& c, nlohmann::json& j) {
  j["steady_speed"] = c.steady ? to_json(*c.steady) : nlohmann::json();
  j["float_header"] = float_json(c);
  j["safe_scale"] = c.safe_scale;
  j["fall_free_scale"] = c.fall_free_scale ? nlohmann::json(*c.fall_free_scale) : nlohmann::json();
  j["steepest_slope"] = slope_json(c);
}

nlohmann::json steps_bound_json(const std::optional<StepsBound>& b) {
  if (!b) return nlohmann::json();
  return {{"steps", b->steps}, {"bound", b->goal.bound}, {"from_reach", b->from_reach}, {"seconds", b->goal.seconds}};
}

/// size / bound, or null without a size (no goal set) or a positive bound.
nlohmann::json ratio_json(const nlohmann::json& size, const std::optional<double>& bound) {
  return size.is_number() && bound && *bound > 0.0 ? nlohmann::json(size.get<double>() / *bound) : nlohmann::json();
}

std::optional<double> bound_of(const std::optional<GoalBound>& b) {
  return b ? std::optional<double>(b->bound) : std::nullopt;
}
std::optional<double> bound_of(const std::optional<StepsBound>& b) {
  return b ? std::optional<double>(b->goal.bound) : std::nullopt;
}

}  // namespace

nlohmann::json summary_json(const DesignedController& c) {
  const VerifyReport& r = c.certificate;
  const bool goal = c.table && r.goal_set;
  const nlohmann::json width = goal ? nlohmann::json(width_of(*r.goal_set)) : nlohmann::json();
  const nlohmann::json radius =
      goal ? nlohmann::json(measure_of(*r.goal_set, c.target, GoalMeasure::radius)) : nlohmann::json();
  const auto number = [](const std::optional<double>& x) { return x ? nlohmann::json(*x) : nlohmann::json(); };
  nlohmann::json j = {{"name", c.name},
                      {"target", c.target},
                      {"max_steps_asked", c.max_steps ? nlohmann::json(*c.max_steps) : nlohmann::json()},
                      {"certified", c.certified()},
                      {"goal_set", range_json(c.table ? r.goal_set : std::nullopt)},
                      {"width", width},
                      {"radius", radius},
                      {"radius_lower_bound", number(bound_of(c.radius_bound))},
                      {"radius_ratio", ratio_json(radius, bound_of(c.radius_bound))},
                      {"max_steps_to_goal", c.table && r.max_steps_to_goal ? nlohmann::json(*r.max_steps_to_goal)
                                                                           : nlohmann::json()},
                      {"width_lower_bound", number(bound_of(c.width_bound))},
                      {"width_ratio", ratio_json(width, bound_of(c.width_bound))},
                      {"steps_width_lower_bound", steps_bound_json(c.steps_bound)},
                      {"steps_width_ratio", ratio_json(width, bound_of(c.steps_bound))},
                      {"steps_radius_lower_bound", steps_bound_json(c.steps_radius_bound)},
                      {"steps_radius_ratio", ratio_json(radius, bound_of(c.steps_radius_bound))},
                      {"designed_goal", c.table ? nlohmann::json(c.designed_goal) : nlohmann::json()},
                      {"front", front_json(c)},
                      {"nodes", c.table ? nlohmann::json(c.table->size()) : nlohmann::json()},
                      {"table", c.table ? table_to_json(*c.table) : nlohmann::json()},
                      {"timed_out", c.timed_out},
                      {"seconds", c.seconds}};
  if (!c.note.empty()) j["note"] = c.note;
  add_deployment_json(c, j);
  return j;
}

nlohmann::json to_json(const DesignedController& c, const Config& config) {
  const VerifyReport& r = c.certificate;
  nlohmann::json steps = nlohmann::json::array();
  for (double node : c.table->speeds()) {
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
  nlohmann::json j = export_header("ipwalk-controller");
  j.update(table_to_json(*c.table));
  j["name"] = c.name;
  j["target"] = c.target;
  j["config"] = to_json(config);
  j["certificate"] = {{"certified", r.certified},
                      {"method", "outward-rounded interval arithmetic over every true speed of [0, speed_max] and "
                                 "every disturbance of the closed box D, including interpolation and clamping"},
                      {"cells", r.cells.size()},
                      {"disturbance", to_json(r.disturbance)},
                      {"goal_set", range_json(r.goal_set)},
                      {"viable_set", r.viable_set},
                      {"max_steps_to_goal", r.max_steps_to_goal ? nlohmann::json(*r.max_steps_to_goal) : nlohmann::json()},
                      {"steps_to_goal_per_node", steps},
                      {"safe_fraction", r.safe_fraction},
                      {"fails_fraction", r.fails_fraction},
                      {"unknown_fraction", r.unknown_fraction}};
  add_deployment_json(c, j);
  j["design"] = {{"max_steps_asked", c.max_steps ? nlohmann::json(*c.max_steps) : nlohmann::json()},
                 {"designed_goal", c.designed_goal},
                 {"designed_steps", c.designed_steps},
                 {"front", front_json(c)}};
  if (!c.note.empty()) j["note"] = c.note;
  return j;
}

nlohmann::json to_json(const DesignReport& report, const std::string& config_label) {
  nlohmann::json controllers = nlohmann::json::array();
  for (const DesignedController& c : report.controllers) controllers.push_back(summary_json(c));
  return {{"config", config_label}, {"controllers", controllers}, {"seconds", report.seconds}};
}

}  // namespace ipwalk
