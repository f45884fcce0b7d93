// ipwalk markov: the answers of the interval Markov chain (markov.hpp),
// averaged over the leg-length strata and the start speed.
#include "ipwalk/markov.hpp"

#include <algorithm>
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
  /// The estimate kept inside the bounds (the weights' midpoints may sum to a
  /// little over 1).
  MarkovBounds bounds() const { return {std::max(0.0, lo), std::clamp(est, std::max(0.0, lo), hi), hi}; }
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
  if (!std::isfinite(o.refine_ratio) || (o.refine_ratio != 0.0 && !(o.refine_ratio >= 1.0)))
    throw InputError("markov: --refine-ratio must be 0 (never split) or a finite number >= 1, got " + text(o.refine_ratio));
  if (o.max_leg_pieces < 1 || o.max_leg_pieces > 1024)
    throw InputError("markov: --max-leg-pieces must be in [1, 1024], got " + std::to_string(o.max_leg_pieces));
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

/// One leg-length stratum (all of D under `uniform`): its dl, its probability
/// and the per-bin bounds of its chain.
struct Stratum {
  Interval leg, weight;
  StratumAnswer answer;
};

/// The strata's per-bin bounds averaged (weights: their probabilities), and
/// those averaged over a uniform start speed.
struct Mixture {
  std::vector<MarkovBounds> fall, goal, horizon;
  MarkovBounds mean_fall, mean_goal, mean_horizon;
};

/// Per-bin bounds averaged over a start speed uniform on [0, speed_max].
Mean uniform_start(const std::vector<MarkovBounds>& per_bin, const std::vector<double>& edges) {
  Mean m;
  for (std::size_t i = 0; i < per_bin.size(); ++i) m.add(share(edges[i], edges[i + 1], edges.back()), per_bin[i]);
  return m;
}

Mixture mix(const std::vector<Stratum>& strata, const std::vector<double>& edges) {
  const std::size_t n = edges.size() - 1;
  Mixture m;
  for (std::size_t i = 0; i < n; ++i) {
    Mean f, g, h;
    for (const Stratum& s : strata) {
      f.add(s.weight, s.answer.fall[i]);
      g.add(s.weight, s.answer.goal[i]);
      h.add(s.weight, s.answer.horizon[i]);
    }
    m.fall.push_back(f.bounds());
    m.goal.push_back(g.bounds());
    m.horizon.push_back(h.bounds());
  }
  m.mean_fall = uniform_start(m.fall, edges).bounds();
  m.mean_goal = uniform_start(m.goal, edges).bounds();
  const Mean mh = uniform_start(m.horizon, edges);
  const double horizon_lo = std::max(0.0, mh.lo), horizon_hi = std::min(1.0, mh.hi);
  m.mean_horizon = {horizon_lo, std::clamp(mh.est, horizon_lo, horizon_hi), horizon_hi};
  return m;
}

/// What the strata share: the scaled config, the table, the options, the
/// verifier's proved bins over all of D (not under paper, where each
/// stratum has its own), the deadline and the goal set.
struct StrataWork {
  const Config& config;
  const ControllerTable& table;
  const MarkovOptions& options;
  bool paper;
  const std::vector<detail::ProvedBin>& proved;
  const Deadline& limit;
  const std::optional<Range>& goal;
};

/// The answers of the strata of `legs`: their chains one after the other
/// (each in parallel over its bins), then their solves side by side (each
/// serial). Empty if the deadline passed before every chain was done.
std::vector<StratumAnswer> solve_strata(const StrataWork& w, const std::vector<Interval>& legs, const char* stage,
                                        std::vector<double>& edges, MarkovReport& r) {
  const auto t0 = std::chrono::steady_clock::now();
  StageProgress building(w.options.progress, stage, legs.size() * static_cast<std::size_t>(w.options.bins));
  std::vector<detail::IntervalChain> chains;
  for (const Interval& leg : legs) {
    // Under paper each stratum's own proof (its narrower dl proves more bins).
    chains.push_back(detail::build_chain(w.config, w.table, w.options, leg, w.paper ? std::vector<detail::ProvedBin>{} : w.proved,
                                         &w.limit, &building));
    if (!chains.back().complete) return {};
  }
  const auto t1 = std::chrono::steady_clock::now();
  std::vector<StratumAnswer> answers(legs.size());
  detail::parallel_for(answers.size(), w.options.threads,
                       [&](std::size_t s) { answers[s] = solve_stratum(chains[s], w.options, w.goal); });
  r.chain_seconds += std::chrono::duration<double>(t1 - t0).count();
  r.solve_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  edges = chains.front().edges;
  return answers;
}

/// The stratum whose bounds on the mean steps to a fall (uniform start)
/// leave the widest gap in the mixture's: weight times (upper - lower).
std::size_t widest_stratum(const std::vector<Stratum>& strata, const std::vector<double>& edges) {
  std::size_t best = 0;
  double widest = -1.0;
  for (std::size_t k = 0; k < strata.size(); ++k) {
    const MarkovBounds b = uniform_start(strata[k].answer.fall, edges).bounds();
    const double gap = strata[k].weight.upper() * (b.upper - b.lower);
    if (gap > widest) {
      widest = gap;
      best = k;
    }
  }
  return best;
}

/// Splits the widest strata in two (equal halves of dl) while the bounds on
/// the mean steps to a fall are finite, further apart than a factor
/// `refine_ratio`, and the strata fewer than `max_leg_pieces`; stops early
/// (keeping what it has, and saying so in the report) where the deadline
/// passes.
void split_strata(const StrataWork& w, std::vector<Stratum>& strata, std::vector<double>& edges, MarkovReport& r) {
  const MarkovOptions& o = w.options;
  const double h = w.config.disturbance.leg_length;
  while (o.refine_ratio > 0.0 && static_cast<int>(strata.size()) < o.max_leg_pieces) {
    const MarkovBounds b = mix(strata, edges).mean_fall;
    if (!(b.upper < kInf) || !(b.lower > 0.0) || b.upper <= o.refine_ratio * b.lower) return;
    const std::size_t k = widest_stratum(strata, edges);
    const Interval leg = strata[k].leg;
    const double mid = 0.5 * (leg.lower() + leg.upper());
    if (!(leg.lower() < mid && mid < leg.upper())) return;
    const std::vector<Interval> halves{Interval(leg.lower(), mid), Interval(mid, leg.upper())};
    std::vector<StratumAnswer> answers = solve_strata(w, halves, "markov: splitting a leg-length stratum", edges, r);
    if (answers.empty()) {
      r.splitting_cut_short = true;
      return;
    }
    strata[k] = {halves[0], share(leg.lower(), mid, 2 * h), std::move(answers[0])};
    strata.insert(strata.begin() + static_cast<std::ptrdiff_t>(k) + 1,
                  Stratum{halves[1], share(mid, leg.upper(), 2 * h), std::move(answers[1])});
  }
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
  const std::vector<Interval> legs = paper ? detail::leg_strata(c.disturbance, options.leg_pieces) : std::vector{Interval(0.0)};
  const std::vector<detail::ProvedBin> proved = paper ? std::vector<detail::ProvedBin>{} : detail::proved_fall_free(c, table, options, &limit);
  const StrataWork work{c, table, options, paper, proved, limit, r.goal_set};
  std::vector<double> edges;
  std::vector<StratumAnswer> answers = solve_strata(work, legs, "markov: building the chain", edges, r);
  r.timed_out = answers.empty();
  if (r.timed_out) return unknown(std::move(r), c.limits.speed_max, start);
  // Stratum s of dl has probability (its width) / (2 dl).
  const double h = c.disturbance.leg_length;
  std::vector<Stratum> strata;
  for (std::size_t s = 0; s < legs.size(); ++s)
    strata.push_back({legs[s], paper ? share(legs[s].lower(), legs[s].upper(), 2 * h) : Interval(1.0), std::move(answers[s])});
  if (paper) split_strata(work, strata, edges, r);
  r.leg_strata = static_cast<int>(strata.size());
  const Mixture m = mix(strata, edges);
  for (std::size_t i = 0; i + 1 < edges.size(); ++i) r.speeds.push_back(0.5 * (edges[i] + edges[i + 1]));
  r.steps_to_fall = m.fall;
  r.steps_to_goal = m.goal;
  r.fall_within_horizon = m.horizon;
  r.mean_steps_to_fall = m.mean_fall;
  r.mean_steps_to_goal = m.mean_goal;
  r.fall_within_horizon_mean = m.mean_horizon;
  // Renewal: a walker restarted after each fall falls once per E[T] steps.
  const auto inverse = [](double x, bool up) { return x == kInf ? 0.0 : up ? R::up(1.0 / x) : R::down(1.0 / x); };
  r.fall_per_step_steady = {inverse(m.mean_fall.upper, false), inverse(m.mean_fall.estimate, false),
                            inverse(m.mean_fall.lower, true)};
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
