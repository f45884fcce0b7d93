// ipwalk markov: the answers of the interval Markov chain (markov.hpp),
// averaged over the leg-length strata and the start speed.
#include "ipwalk/markov.hpp"

#include <chrono>
#include <cmath>
#include <limits>

#include "ipwalk/detail/markov_chain.hpp"
#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/verify.hpp"

namespace ipwalk {
namespace {

using R = OutwardRounding;
using detail::Absorbing;
using detail::Sense;
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string text(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

/// Per-bin bounds of one stratum.
struct StratumAnswer {
  std::vector<MarkovBounds> fall, goal, horizon;
};

Absorbing absorbing(int bins, double exit_value, double fall_value) {
  Absorbing a{std::vector<char>(static_cast<std::size_t>(bins) + 2, 0), std::vector<double>(static_cast<std::size_t>(bins) + 2, 0.0)};
  a.absorbing[static_cast<std::size_t>(bins)] = a.absorbing[static_cast<std::size_t>(bins) + 1] = 1;
  a.value[static_cast<std::size_t>(bins)] = exit_value;
  a.value[static_cast<std::size_t>(bins) + 1] = fall_value;
  return a;
}

/// Bins of the goal set as absorbing states (value 0): `inside` only the bins
/// that lie in it, else every bin that meets it.
Absorbing with_goal(Absorbing a, const std::vector<double>& edges, const Range& goal, bool inside) {
  for (std::size_t i = 0; i + 1 < edges.size(); ++i) {
    const bool in = inside ? edges[i] >= goal[0] && edges[i + 1] <= goal[1] : edges[i + 1] >= goal[0] && edges[i] <= goal[1];
    if (in) a.absorbing[i] = 1;
  }
  return a;
}

StratumAnswer solve_stratum(const detail::IntervalChain& c, const MarkovOptions& o, const std::optional<Range>& goal) {
  const int n = c.bins;
  StratumAnswer s;
  s.fall.resize(static_cast<std::size_t>(n));
  s.goal.assign(static_cast<std::size_t>(n), MarkovBounds{kInf, kInf, kInf});
  s.horizon.resize(static_cast<std::size_t>(n));
  // Falling is the extreme outcome: 0 more steps, or certain fall.
  const auto t_lo = detail::expected_steps(c.pessimistic, absorbing(n, 0.0, 0.0), Sense::min);
  const auto t_hi = detail::expected_steps(c.optimistic, absorbing(n, kInf, 0.0), Sense::max);
  const auto p_hi = detail::iterate_horizon(c.pessimistic, absorbing(n, 1.0, 1.0), Sense::max, o.horizon);
  const auto p_lo = detail::iterate_horizon(c.optimistic, absorbing(n, 0.0, 1.0), Sense::min, o.horizon);
  std::vector<char> none(static_cast<std::size_t>(n) + 2, 0);
  const auto t_est = detail::expected_steps_point(c.estimate, none);  // exit counts as a fall
  std::vector<double> fall_value(static_cast<std::size_t>(n) + 2, 0.0);
  fall_value[static_cast<std::size_t>(n)] = fall_value[static_cast<std::size_t>(n) + 1] = 1.0;
  const auto p_est = detail::horizon_point(c.estimate, fall_value, o.horizon);
  for (std::size_t i = 0; i < static_cast<std::size_t>(n); ++i) {
    s.fall[i] = {t_lo[i], std::clamp(t_est[i], t_lo[i], t_hi[i]), t_hi[i]};
    s.horizon[i] = {p_lo[i], std::clamp(p_est[i], p_lo[i], p_hi[i]), p_hi[i]};
  }
  if (goal) {
    const auto g_lo = detail::expected_steps(c.pessimistic, with_goal(absorbing(n, 0.0, 0.0), c.edges, *goal, false), Sense::min);
    const auto g_hi = detail::expected_steps(c.optimistic, with_goal(absorbing(n, kInf, 0.0), c.edges, *goal, true), Sense::max);
    std::vector<char> in(static_cast<std::size_t>(n) + 2, 0);
    for (std::size_t i = 0; i < static_cast<std::size_t>(n); ++i) {
      const double centre = 0.5 * (c.edges[i] + c.edges[i + 1]);
      in[i] = centre >= (*goal)[0] && centre <= (*goal)[1];
    }
    const auto g_est = detail::expected_steps_point(c.estimate, in);
    for (std::size_t i = 0; i < static_cast<std::size_t>(n); ++i)
      s.goal[i] = {g_lo[i], std::clamp(g_est[i], g_lo[i], g_hi[i]), g_hi[i]};
  }
  return s;
}

/// Weighted sums of bounds: lower ends with rounded-down weights, upper ends
/// with rounded-up ones (the weights are probabilities given as intervals).
struct Mean {
  double lo = 0.0, est = 0.0, hi = 0.0;
  void add(const Interval& w, const MarkovBounds& b) {
    // Exact zeros stay exact (a proved "no fall" is 0, not a rounding above it).
    if (b.lower != 0.0) lo = R::down(lo + R::down(w.lower() * b.lower));
    est += 0.5 * (w.lower() + w.upper()) * b.estimate;
    if (b.upper != 0.0) hi = b.upper == kInf || hi == kInf ? kInf : R::up(hi + R::up(w.upper() * b.upper));
  }
  MarkovBounds bounds() const { return {std::max(0.0, lo), est, hi}; }
};

Interval share(double a, double b, double total) {
  return total > 0.0 ? (Interval(b) - Interval(a)) / Interval(total) : Interval(1.0);
}

}  // namespace

std::string_view to_string(MarkovDistribution d) { return d == MarkovDistribution::paper ? "paper" : "uniform"; }

MarkovDistribution markov_distribution_from_string(std::string_view name) {
  if (name == "paper") return MarkovDistribution::paper;
  if (name == "uniform") return MarkovDistribution::uniform;
  throw InputError("markov: --distribution must be 'paper' or 'uniform', got '" + std::string(name) + "'");
}

std::string_view to_string(MarkovTransitions t) { return t == MarkovTransitions::linear ? "linear" : "boxes"; }

MarkovTransitions markov_transitions_from_string(std::string_view name) {
  if (name == "linear") return MarkovTransitions::linear;
  if (name == "boxes") return MarkovTransitions::boxes;
  throw InputError("markov: --transitions must be 'linear' or 'boxes', got '" + std::string(name) + "'");
}

void check(const MarkovOptions& o) {
  if (o.bins <= 0 || o.bins > MarkovOptions::kMaxBins)
    throw InputError("markov: --bins must be an integer in [1, " + std::to_string(MarkovOptions::kMaxBins) + "], got " +
                     std::to_string(o.bins));
  if (!(o.scale > 0.0) || !std::isfinite(o.scale)) throw InputError("markov: --scale must be a finite number > 0, got " + text(o.scale));
  for (const auto& [name, v] : {std::pair<const char*, int>{"speed_error_pieces", o.speed_error_pieces},
                                {"angle_error_pieces", o.angle_error_pieces}, {"leg_pieces", o.leg_pieces},
                                {"push_error_pieces", o.push_error_pieces}, {"horizon", o.horizon}})
    if (v < 1 || v > 100000) throw InputError(std::string("markov: ") + name + " must be in [1, 100000], got " + std::to_string(v));
  for (const auto& [name, v] : {std::pair<const char*, int>{"linear_speed_pieces", o.linear_speed_pieces},
                                {"linear_angle_pieces", o.linear_angle_pieces}, {"linear_push_pieces", o.linear_push_pieces}})
    if (v < 1 || v > MarkovOptions::kMaxLinearPieces)
      throw InputError(std::string("markov: ") + name + " must be in [1, " + std::to_string(MarkovOptions::kMaxLinearPieces) +
                       "], got " + std::to_string(v));
  if (o.refine_depth < 0 || o.refine_depth > 30)
    throw InputError("markov: refine_depth must be in [0, 30], got " + std::to_string(o.refine_depth));
}

namespace {

/// Every bound unknown (the time limit left the chain unfinished): [0, inf]
/// steps, [0, 1] probabilities, no estimate.
MarkovReport unknown(MarkovReport r, double speed_max, std::chrono::steady_clock::time_point start) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const MarkovBounds steps{0.0, nan, kInf}, probability{0.0, nan, 1.0};
  r.speeds.clear();
  for (int k = 0; k < r.bins; ++k) r.speeds.push_back(speed_max * (k + 0.5) / r.bins);
  r.steps_to_fall.assign(static_cast<std::size_t>(r.bins), steps);
  r.steps_to_goal.assign(static_cast<std::size_t>(r.bins), steps);
  r.fall_within_horizon.assign(static_cast<std::size_t>(r.bins), probability);
  r.mean_steps_to_fall = r.mean_steps_to_goal = steps;
  r.fall_within_horizon_mean = r.fall_per_step_steady = probability;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

}  // namespace

MarkovReport markov(const Config& config, const ControllerTable& table, const MarkovOptions& options) {
  require_subnormals();
  check(options);
  const auto start = std::chrono::steady_clock::now();
  const Deadline limit(options.time_limit, "markov");
  const Config c = scaled(config, options.scale);
  MarkovReport r;
  r.bins = options.bins;
  r.scale = options.scale;
  r.distribution = options.distribution;
  r.horizon = options.horizon;
  r.goal_set = options.goal_set;
  if (!r.goal_set && options.target) {
    VerifyOptions v;
    v.search = false;
    v.threads = options.threads;
    r.goal_set = verify(config, table, *options.target, v).goal_set;
  }
  const bool paper = options.distribution == MarkovDistribution::paper && c.disturbance.leg_length > 0.0;
  const int strata = paper ? options.leg_pieces : 1;
  std::vector<Mean> fall(static_cast<std::size_t>(options.bins)), goal(fall.size()), horizon(fall.size());
  std::vector<double> edges;
  const std::vector<detail::ProvedBin> proved = detail::proved_fall_free(c, table, options, &limit);  // shared by the strata
  // The chains one after the other (each in parallel over its bins), then
  // the strata's solves side by side (each serial).
  std::vector<detail::IntervalChain> chains;
  const auto t0 = std::chrono::steady_clock::now();
  StageProgress building(options.progress, "markov: building the chain", static_cast<std::size_t>(strata * options.bins));
  for (int s = 0; s < strata && !r.timed_out; ++s) {
    chains.push_back(detail::build_chain(c, table, options, s, proved, &limit, &building));
    r.timed_out = !chains.back().complete;
  }
  const auto t1 = std::chrono::steady_clock::now();
  if (r.timed_out) return unknown(std::move(r), c.limits.speed_max, start);
  std::vector<StratumAnswer> answers(static_cast<std::size_t>(strata));
  detail::parallel_for(answers.size(), options.threads,
                       [&](std::size_t s) { answers[s] = solve_stratum(chains[s], options, r.goal_set); });
  r.chain_seconds = std::chrono::duration<double>(t1 - t0).count();
  r.solve_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  for (int s = 0; s < strata; ++s) {
    // Stratum s of dl has probability (its width) / (2 dl).
    const double h = c.disturbance.leg_length;
    const Interval w = paper ? share(s == 0 ? -h : -h + 2 * h * s / strata, s == strata - 1 ? h : -h + 2 * h * (s + 1) / strata, 2 * h)
                             : Interval(1.0);
    const StratumAnswer& a = answers[static_cast<std::size_t>(s)];
    for (std::size_t i = 0; i < fall.size(); ++i) {
      fall[i].add(w, a.fall[i]);
      goal[i].add(w, a.goal[i]);
      horizon[i].add(w, a.horizon[i]);
    }
  }
  edges = chains.front().edges;
  Mean mf, mg, mh;
  for (std::size_t i = 0; i < fall.size(); ++i) {
    r.speeds.push_back(0.5 * (edges[i] + edges[i + 1]));
    r.steps_to_fall.push_back(fall[i].bounds());
    r.steps_to_goal.push_back(goal[i].bounds());
    r.fall_within_horizon.push_back(horizon[i].bounds());
    const Interval w = share(edges[i], edges[i + 1], edges.back());  // uniform start speed
    mf.add(w, r.steps_to_fall.back());
    mg.add(w, r.steps_to_goal.back());
    mh.add(w, r.fall_within_horizon.back());
  }
  r.mean_steps_to_fall = mf.bounds();
  r.mean_steps_to_goal = mg.bounds();
  r.fall_within_horizon_mean = {std::max(0.0, mh.lo), mh.est, std::min(1.0, mh.hi)};
  // Renewal: a walker restarted after each fall falls once per E[T] steps.
  const auto inverse = [](double x, bool up) { return x == kInf ? 0.0 : up ? R::up(1.0 / x) : R::down(1.0 / x); };
  r.fall_per_step_steady = {inverse(mf.hi, false), inverse(mf.est, false), inverse(mf.lo, true)};
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

namespace {
nlohmann::json number_or_null(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }
}  // namespace

nlohmann::json to_json(const MarkovBounds& b) {
  return {{"lower", number_or_null(b.lower)}, {"estimate", number_or_null(b.estimate)}, {"upper", number_or_null(b.upper)}};
}

nlohmann::json summary_json(const MarkovBounds& mean_steps_to_fall, const MarkovBounds& fall_within_1000_steps,
                            const MarkovBounds& fall_per_step_steady) {
  return {{"mean_steps_to_fall", to_json(mean_steps_to_fall)},
          {"fall_within_1000_steps", to_json(fall_within_1000_steps)},
          {"fall_per_step_steady", to_json(fall_per_step_steady)}};
}

nlohmann::json to_json(const MarkovReport& r) {
  const auto arrays = [&](const std::vector<MarkovBounds>& v) {
    nlohmann::json lo = nlohmann::json::array(), est = nlohmann::json::array(), hi = nlohmann::json::array();
    for (const MarkovBounds& b : v) {
      lo.push_back(number_or_null(b.lower));
      est.push_back(number_or_null(b.estimate));
      hi.push_back(number_or_null(b.upper));
    }
    return nlohmann::json{{"lower", lo}, {"estimate", est}, {"upper", hi}};
  };
  nlohmann::json j = {{"bins", r.bins},
                      {"scale", r.scale},
                      {"distribution", std::string(to_string(r.distribution))},
                      {"speeds", r.speeds},
                      {"steps_to_fall", arrays(r.steps_to_fall)},
                      {"steps_to_goal", arrays(r.steps_to_goal)},
                      {"summary", summary_json(r.mean_steps_to_fall, r.fall_within_horizon_mean, r.fall_per_step_steady)},
                      {"seconds", r.seconds}};
  if (r.timed_out) j["timed_out"] = true;  // the layout otherwise
  return j;
}

}  // namespace ipwalk
