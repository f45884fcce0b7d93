#include "ipwalk/limits.hpp"

#include <chrono>

#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/io.hpp"

namespace ipwalk {
namespace {

using Clock = std::chrono::steady_clock;

/// Where the fine engine certifies nothing (a target near speed_max, where
/// the goal must reach it): what `ipwalk design` certifies in the measure,
/// with any number of steps and no margin. Also an upper bound.
std::optional<DesignedController> designed(const Config& config, double target, GoalMeasure measure,
                                           const VerifyOptions& verify) {
  if (Clock::now() > verify.deadline) return std::nullopt;
  DesignOptions o;
  o.objective = measure;
  o.max_steps.reset();
  o.bound.reset();
  o.steps_radius_bound = false;
  o.steady_runs = 0;
  o.float_table = false;
  o.safe_scale = 1.0;
  o.fall_free_scale_max = 0.0;
  o.threads = 1;
  o.verify = verify;
  o.verify.search = false;
  DesignedController c = design(config, {target}, o).controllers[0];
  if (!c.table || !c.certificate.certified || !c.certificate.goal_set) return std::nullopt;
  return c;
}

/// The certified controller of least `measure` the fine design engine finds:
/// its narrowest invariant goal, widened by each excess in turn until a
/// table certifies.
std::optional<DesignedController> certified_narrowest(const Config& config, double target, GoalMeasure measure,
                                                      const LimitsOptions& options, const VerifyOptions& verify) {
  const EngineResolution resolution = fine_resolution(config);
  const WindowModel model = design_model(config, resolution);
  FrontOptions fo = design_front_options(config, resolution, verify);
  fo.max_steps = 60;
  // Steps are not the point here: a ring margin just above the verifier's
  // refined cells at the goal's edges lets narrower goals be entered at all.
  fo.synthesis.ring_margin *= 0.25;
  const std::optional<Range> narrowest = narrowest_invariant_goal(model, target, fo, measure);
  if (!narrowest) return designed(config, target, measure, verify);
  VerifyOptions quick = verify;
  quick.search = false;
  const double size = measure_of(*narrowest, target, measure);
  for (double excess : options.excesses) {
    if (Clock::now() > verify.deadline) return std::nullopt;  // time limit: no upper bound
    // Widen where the goal has room: its top for the width, both ends for the radius.
    const double e = excess * size;
    const Range goal = measure == GoalMeasure::width
                           ? Range{(*narrowest)[0], std::min(config.limits.speed_max, (*narrowest)[1] + e)}
                           : Range{std::max(0.0, (*narrowest)[0] - e), std::min(config.limits.speed_max, (*narrowest)[1] + e)};
    DesignedController c = certify_goal(config, model, fo, target, goal, false, config.engine.max_nodes, quick);
    if (c.table && c.certificate.certified && c.certificate.goal_set) {
      c.narrowest = narrowest;
      return c;
    }
  }
  return designed(config, target, measure, verify);
}

}  // namespace

std::optional<double> TargetLimits::width_upper() const {
  if (!narrowest || !narrowest->certificate.goal_set) return std::nullopt;
  return measure_of(*narrowest->certificate.goal_set, target, GoalMeasure::width);
}

bool TargetLimits::bounds_timed_out() const {
  return (width_bound && width_bound->timed_out) || (radius_bound && radius_bound->timed_out) ||
         (steps_bound && steps_bound->goal.timed_out) || (steps_radius_bound && steps_radius_bound->goal.timed_out);
}

std::optional<double> TargetLimits::radius_upper() const {
  std::optional<double> best;
  for (const auto* c : {&narrowest, &centred}) {
    if (!*c || !(*c)->certificate.goal_set) continue;
    const double r = measure_of(*(*c)->certificate.goal_set, target, GoalMeasure::radius);
    if (!best || r < *best) best = r;
  }
  return best;
}

LimitsReport limits(const Config& config, const std::vector<double>& targets_in, const LimitsOptions& options) {
  const auto start = Clock::now();
  const std::vector<double> targets = checked_targets(config, targets_in, "limits");
  VerifyOptions verify = options.verify;
  if (verify.cells <= 0) verify.cells = config.verify_cells;
  verify.threads = 1;
  BoundOptions bound = options.bound;
  bound.deadline = std::min(bound.deadline, verify.deadline);
  LimitsReport report;
  report.targets.resize(targets.size());
  // Independent jobs per target, one thread each: the two proofs, the two
  // certified controllers, and the two K-step proofs if asked for.
  constexpr std::size_t kQuick = 4;
  const std::size_t per_target = options.steps > 0 ? kQuick + 2 : kQuick, n = targets.size();
  std::vector<Clock::duration> spent(per_target * n);
  StageProgress progress(options.progress, "limits: bounds and controllers", spent.size());
  // The K-step proofs (the longest) last, so that a time limit leaves the others done.
  detail::parallel_for(spent.size(), options.threads, [&](std::size_t job) {
    const auto job_start = Clock::now();
    const std::size_t k = job < kQuick * n ? job / kQuick : (job - kQuick * n) % n;
    const std::size_t kind = job < kQuick * n ? job % kQuick : kQuick + (job - kQuick * n) / n;
    TargetLimits& t = report.targets[k];
    const double target = targets[k];
    switch (kind) {
      case 0: t.width_bound = width_lower_bound(config, target, bound); break;
      case 1: t.radius_bound = radius_lower_bound(config, target, bound); break;
      case 2: t.narrowest = certified_narrowest(config, target, GoalMeasure::width, options, verify); break;
      case 3: t.centred = certified_narrowest(config, target, GoalMeasure::radius, options, verify); break;
      case 4: t.steps_radius_bound = steps_radius_lower_bound(config, target, options.steps, bound); break;
      default: t.steps_bound = steps_width_lower_bound(config, target, options.steps, bound); break;
    }
    spent[per_target * k + kind] = Clock::now() - job_start;
    progress.done();
  });
  for (std::size_t k = 0; k < targets.size(); ++k) {
    report.targets[k].target = targets[k];
    Clock::duration total{};
    for (std::size_t j = 0; j < per_target; ++j) total += spent[per_target * k + j];
    report.targets[k].seconds = std::chrono::duration<double>(total).count();
  }
  report.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  // Unknown only where the deadline cut something short: a bound stopped
  // early, or a controller missing past it.
  const bool late = Clock::now() > verify.deadline;
  for (const TargetLimits& t : report.targets) {
    report.timed_out = report.timed_out || t.bounds_timed_out() || (late && (!t.narrowest || !t.centred));
  }
  return report;
}

namespace {

nlohmann::json steps_json(const std::optional<StepsBound>& b, const char* tried) {
  if (!b) return nlohmann::json();
  return {{"steps", b->steps}, {"bound", b->goal.bound}, {"from_reach", b->from_reach}, {tried, b->goal.boxes},
          {"seconds", b->goal.seconds}};
}

}  // namespace

nlohmann::json to_json(const LimitsReport& report) {
  nlohmann::json targets = nlohmann::json::array();
  const auto number = [](const std::optional<double>& x) { return x ? nlohmann::json(*x) : nlohmann::json(); };
  for (const TargetLimits& t : report.targets) {
    const auto bound = [](const std::optional<GoalBound>& b) { return b ? std::optional<double>(b->bound) : std::nullopt; };
    const std::optional<double> wl = bound(t.width_bound), wu = t.width_upper();
    const std::optional<double> rl = bound(t.radius_bound), ru = t.radius_upper();
    const auto controller = [](const std::optional<DesignedController>& c) {
      if (!c || !c->table) return nlohmann::json();
      return nlohmann::json{{"goal_set", c->certificate.goal_set ? nlohmann::json(*c->certificate.goal_set) : nlohmann::json()},
                            {"max_steps_to_goal", c->certificate.max_steps_to_goal ? nlohmann::json(*c->certificate.max_steps_to_goal)
                                                                                   : nlohmann::json()},
                            {"certified", c->certificate.certified},
                            {"table", table_to_json(*c->table)}};
    };
    targets.push_back({{"target", t.target},
                       {"width_lower_bound", number(wl)},
                       {"width_upper_bound", number(wu)},
                       {"width_ratio", wl && wu && *wl > 0.0 ? nlohmann::json(*wu / *wl) : nlohmann::json()},
                       {"radius_lower_bound", number(rl)},
                       {"radius_upper_bound", number(ru)},
                       {"radius_ratio", rl && ru && *rl > 0.0 ? nlohmann::json(*ru / *rl) : nlohmann::json()},
                       {"goal_set_upper_bound", t.narrowest && t.narrowest->certificate.goal_set
                                                    ? nlohmann::json(*t.narrowest->certificate.goal_set)
                                                    : nlohmann::json()},
                       {"narrowest_controller", controller(t.narrowest)},
                       {"centred_controller", controller(t.centred)},
                       {"steps_width_lower_bound", steps_json(t.steps_bound, "widths_tried")},
                       {"steps_radius_lower_bound", steps_json(t.steps_radius_bound, "radii_tried")},
                       {"bounds_timed_out", t.bounds_timed_out()},
                       {"seconds", t.seconds}});
  }
  return {{"targets", targets},
          {"seconds", report.seconds},
          {"timed_out", report.timed_out},
          {"assumptions",
           "lower bounds: the step map and failure modes of docs/model.md; errors anywhere in the closed box D at every "
           "step (only its corners in dl and dphi and the ends of dp are used); commands in [0, push_off_max] x [0, "
           "step_angle_max], any function of the measured speed; a goal set is an interval of true speeds holding "
           "the target that is robustly invariant; for steps_width_lower_bound also one that every true speed of [0, "
           "speed_max], standstill and speed_max included, enters within that many worst-case steps. Upper bounds: goal sets the verifier certifies for controllers "
           "ipwalk builds."}};
}

}  // namespace ipwalk
