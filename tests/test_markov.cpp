// The interval Markov chain (markov.hpp): sub-box enclosures hold every
// sampled step, a certified table gets "no fall possible", the Monte Carlo
// estimate lies inside the proved bounds, bad options are refused.
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "fixtures.hpp"
#include "ipwalk/design.hpp"
#include "ipwalk/detail/markov_chain.hpp"
#include "ipwalk/markov.hpp"
#include "ipwalk/nlp.hpp"
#include "ipwalk/robustness.hpp"
#include "ipwalk/simulate.hpp"

namespace ipwalk {
namespace {

using testing::paper_config;
using testing::source_path;

ControllerTable constant_p6() { return read_table(source_path("grids/constant-p6-phi0.3.csv"), std::nullopt); }

/// A random sub-interval of [-half, half] (sometimes a point).
Interval random_part(std::mt19937_64& rng, double half) {
  std::uniform_real_distribution<double> u(-half, half);
  double a = u(rng), b = u(rng);
  if (a > b) std::swap(a, b);
  if (rng() % 8 == 0) b = a;
  return Interval(a, b);
}

double inside(std::mt19937_64& rng, const Interval& x) {
  return std::uniform_real_distribution<double>(x.lower(), x.upper())(rng);
}

/// Random points of random sub-boxes lie inside the sub-box enclosure: every
/// excluded mode is absent, every certain one present, every fall-free next
/// speed inside [next_lo, next_hi].
void check_sub_boxes(const Config& c, const ControllerTable& table, std::uint64_t seed, int boxes, int points) {
  std::mt19937_64 rng(seed);
  const Disturbance& d = c.disturbance;
  int checked = 0;
  for (int b = 0; b < boxes; ++b) {
    const double w0 = std::uniform_real_distribution<double>(0.0, c.limits.speed_max)(rng);
    const double w1 = std::min(c.limits.speed_max, w0 + std::uniform_real_distribution<double>(0.0, 0.05)(rng));
    const Interval speed(w0, w1);
    const DisturbanceBox box{random_part(rng, d.leg_length), random_part(rng, d.push_off),
                             random_part(rng, d.step_angle), random_part(rng, d.speed)};
    const StepEnclosure e = enclose_closed_loop(c, table, speed, box);
    for (int k = 0; k < points; ++k) {
      const double w = inside(rng, speed);
      const DisturbanceSample<double> x{inside(rng, box.leg_length), inside(rng, box.push_off),
                                        inside(rng, box.step_angle), inside(rng, box.speed)};
      const Step<double> s = closed_loop_step(table, c.walker, w, x);
      for (FailureMode m : kFailureModes) {
        const double margin = s.margins[static_cast<std::size_t>(m)];
        if (e.status(m) == ModeStatus::excluded) {
          ASSERT_GT(margin, 0.0) << "box " << b << " mode " << to_string(m);
        }
        if (e.status(m) == ModeStatus::certain) {
          ASSERT_LE(margin, 0.0) << "box " << b << " mode " << to_string(m);
        }
      }
      if (!first_failure(s)) {
        ASSERT_FALSE(e.next_empty()) << "box " << b;
        const double tol = 1e-12 * (1.0 + s.speed_next);  // the double step's own rounding
        ASSERT_GE(s.speed_next, e.next_lo - tol) << "box " << b;
        ASSERT_LE(s.speed_next, e.next_hi + tol) << "box " << b;
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, boxes * points / 4);  // the test saw many fall-free steps
}

TEST(MarkovEnclosure, RandomPointsOfSubBoxesLieInside) {
  const Config c = paper_config();
  check_sub_boxes(c, constant_p6(), 1, 2000, 100);
  check_sub_boxes(c, testing::deadbeat_table(c, 1.279, 0.3, 12), 2, 2000, 100);
  check_sub_boxes(scaled(c, 2.0), testing::deadbeat_table(c, 1.0, 0.25, 7), 3, 2000, 100);
}

MarkovOptions small(int bins);

/// Hand-made chains with known horizon probabilities: a ladder 0 -> 1 -> ...
/// -> 9 -> fall (bin 0 falls at step 10 exactly, not before), and a bin that
/// falls or stays with probability 1/2 each (P(fall within k) = 1 - 2^-k).
/// The iteration may stop early only at a true fixed point, so both must come
/// out as the exact answers, whatever the horizon.
TEST(MarkovSolve, HorizonOfHandMadeChainsIsExact) {
  using detail::Sense;
  const int n = 10;
  std::vector<detail::ChainRow> ladder(n);
  for (int i = 0; i < n; ++i) ladder[static_cast<std::size_t>(i)].items = {{1.0, i + 1, i + 1}};  // bin n is "fall"
  detail::Absorbing a{std::vector<char>(n + 2, 0), std::vector<double>(n + 2, 0.0)};
  a.absorbing[n] = a.absorbing[n + 1] = 1;
  a.value[n] = a.value[n + 1] = 1.0;
  for (Sense sense : {Sense::min, Sense::max}) {
    const auto p9 = detail::iterate_horizon(ladder, a, sense, 9);
    const auto p1000 = detail::iterate_horizon(ladder, a, sense, 1000);
    EXPECT_EQ(p9[0], 0.0);  // ten steps to fall: not within nine
    EXPECT_GT(p9[1], 0.999);
    EXPECT_GT(p1000[0], 0.999);
    EXPECT_LE(p1000[0], 1.0);
  }
  std::vector<detail::ChainRow> coin(1);
  coin[0].items = {{0.5, 0, 0}, {0.5, 1, 1}};
  detail::Absorbing b{{0, 1, 1}, {0.0, 1.0, 1.0}};
  for (int k : {1, 3, 20, 1000}) {
    const double exact = 1.0 - std::ldexp(1.0, -k);
    const double lower = detail::iterate_horizon(coin, b, Sense::min, k)[0];
    const double upper = detail::iterate_horizon(coin, b, Sense::max, k)[0];
    EXPECT_LE(lower, exact) << k;
    EXPECT_GE(upper, exact) << k;
    EXPECT_NEAR(lower, exact, 1e-12) << k;
    EXPECT_NEAR(upper, exact, 1e-12) << k;
  }
}

/// A fall as rare as 1e-12 per step: two bins that fall with 1e-12 and
/// 2e-12 and otherwise land anywhere in both. The least expected steps
/// (the adversary always picks bin 1) are 1 / 2e-12 from bin 1 and one more
/// step plus (1 - 1e-12) of that from bin 0; the greatest (always bin 0) are
/// 1e12 and 1 + (1 - 2e-12) 1e12. The proved bounds must hold them and lie
/// within a few per cent of them (the check's rounding is a relative 1e-14,
/// about 0.01 steps here, against the one step per row it has to spare).
TEST(MarkovSolve, ExpectedStepsOfARareFallAreProvedCloseToExact) {
  using detail::Sense;
  const double p0 = 1e-12, p1 = 2e-12;
  std::vector<detail::ChainRow> rows(2);
  rows[0].items = {{1.0 - p0, 0, 1}, {p0, 3, 3}};  // states: bins 0, 1, exit 2, fall 3
  rows[1].items = {{1.0 - p1, 0, 1}, {p1, 3, 3}};
  for (detail::ChainRow& r : rows) r.deficit = std::max(0.0, 1.0 - (r.items[0].mass + r.items[1].mass));
  detail::Absorbing a{{0, 0, 1, 1}, {0.0, 0.0, 0.0, 0.0}};
  const std::vector<double> lo = detail::expected_steps(rows, a, Sense::min);
  a.value[2] = std::numeric_limits<double>::infinity();  // exit: never falls
  const std::vector<double> hi = detail::expected_steps(rows, a, Sense::max);
  const double lo1 = 1.0 / p1, lo0 = 1.0 + (1.0 - p0) * lo1, hi0 = 1.0 / p0, hi1 = 1.0 + (1.0 - p1) * hi0;
  const std::vector<double> exact_lo{lo0, lo1}, exact_hi{hi0, hi1};
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_LE(lo[i], exact_lo[i] * (1 + 1e-9)) << i;
    EXPECT_GE(lo[i], 0.95 * exact_lo[i]) << i;
    EXPECT_GE(hi[i], exact_hi[i] * (1 - 1e-9)) << i;
    EXPECT_LE(hi[i], 1.05 * exact_hi[i]) << i;
  }
}

/// A leg-length stratum's own proof: the verifier's enclosure over the
/// stratum's dl only proves more bins fall-free than over all of D (the
/// paper's slow NLP table, which falls only with short legs), and what it
/// proves holds: random steps from a proved bin, with dl in the stratum and
/// the other errors anywhere in D, do not fall and land inside the enclosure.
TEST(MarkovChain, AStratumsProofHoldsForItsLegLengths) {
  const Config c = paper_config();
  const ControllerTable table = *design_nlp(c, c.targets[0], 50).table();
  MarkovOptions o = small(200);
  const std::vector<detail::ProvedBin> all = detail::proved_fall_free(c, table, o);
  const auto count = [](const std::vector<detail::ProvedBin>& p) {
    return std::count_if(p.begin(), p.end(), [](const detail::ProvedBin& b) { return b.fall_free; });
  };
  const std::vector<Interval> legs = detail::leg_strata(c.disturbance, 6);
  std::mt19937_64 rng(5);
  const Disturbance& d = c.disturbance;
  int checked = 0;
  for (const Interval& leg : {legs.front(), legs.back()}) {
    const std::vector<detail::ProvedBin> proved = detail::proved_fall_free(c, table, o, nullptr, leg);
    EXPECT_GE(count(proved), count(all));
    for (std::size_t i = 0; i < proved.size(); ++i) {
      if (!proved[i].fall_free) continue;
      const double w0 = c.limits.speed_max * static_cast<double>(i) / o.bins;
      const double w1 = c.limits.speed_max * static_cast<double>(i + 1) / o.bins;
      for (int k = 0; k < 40; ++k) {
        // The corners of (w, dl, dp, dphi, dw) first, where the enclosure is
        // tightest, then random points.
        const auto pick = [&](const Interval& x, int bit) {
          return k < 32 ? ((k >> bit) & 1 ? x.upper() : x.lower()) : inside(rng, x);
        };
        const double w = pick(Interval(w0, w1), 0), dl = pick(leg, 1);
        const DisturbanceSample<double> x{dl, pick(Interval(-d.push_off, d.push_off), 2),
                                          pick(Interval(-d.step_angle, d.step_angle), 3), pick(Interval(-d.speed, d.speed), 4)};
        const Step<double> s = closed_loop_step(table, c.walker, w, x);
        ASSERT_FALSE(first_failure(s)) << "bin " << i << " dl " << dl;
        const double tol = 1e-12 * (1.0 + s.speed_next);
        ASSERT_GE(s.speed_next, proved[i].next_lo - tol) << "bin " << i;
        ASSERT_LE(s.speed_next, proved[i].next_hi + tol) << "bin " << i;
        ++checked;
      }
    }
  }
  EXPECT_GT(count(detail::proved_fall_free(c, table, o, nullptr, legs.back())), count(all));  // the longest legs: more
  EXPECT_GT(checked, 1000);
}

/// Random closed-loop steps from each bin land where the chain's rows say
/// they may, and the sampled fall frequency lies between the rows' proved
/// fall masses (sure falls of the optimistic row, sure or undecided falls of
/// the pessimistic one), within 5 standard errors.
TEST(MarkovChain, SampledStepsAgreeWithTheRows) {
  const Config c = paper_config();
  const ControllerTable table = constant_p6();
  MarkovOptions o = small(50);
  o.distribution = MarkovDistribution::uniform;
  const detail::IntervalChain chain = detail::build_chain(c, table, o, detail::leg_strata(c.disturbance, o.leg_pieces)[0]);
  std::mt19937_64 rng(5);
  const Disturbance& d = c.disturbance;
  const int fall = chain.fall_state(), samples = 4000;
  for (int i = 0; i < chain.bins; ++i) {
    const auto& pess = chain.pessimistic[static_cast<std::size_t>(i)];
    const auto& opt = chain.optimistic[static_cast<std::size_t>(i)];
    double sure = 0.0, possible = 0.0;
    for (const auto& it : opt.items) if (it.lo == fall) sure += it.mass;
    for (const auto& it : pess.items) if (it.lo == fall) possible += it.mass;
    possible += pess.deficit;
    int falls = 0;
    for (int k = 0; k < samples; ++k) {
      const double w = inside(rng, Interval(chain.edges[static_cast<std::size_t>(i)], chain.edges[static_cast<std::size_t>(i) + 1]));
      const DisturbanceSample<double> x{inside(rng, Interval(-d.leg_length, d.leg_length)), inside(rng, Interval(-d.push_off, d.push_off)),
                                        inside(rng, Interval(-d.step_angle, d.step_angle)), inside(rng, Interval(-d.speed, d.speed))};
      const Step<double> s = closed_loop_step(table, c.walker, w, x);
      if (first_failure(s)) {
        ++falls;
        continue;
      }
      const auto next = std::upper_bound(chain.edges.begin(), chain.edges.end(), s.speed_next) - chain.edges.begin() - 1;
      const int j = s.speed_next > chain.edges.back() ? chain.exit_state() : static_cast<int>(std::min<long>(next, chain.bins - 1));
      bool covered = false;
      for (const auto& it : opt.items) covered = covered || (it.lo <= j && j <= it.hi);
      ASSERT_TRUE(covered) << "bin " << i << " next " << s.speed_next;
    }
    const double p = static_cast<double>(falls) / samples, se = std::sqrt(0.25 / samples);
    EXPECT_LE(sure, p + 5 * se) << "bin " << i;
    EXPECT_GE(possible, p - 5 * se) << "bin " << i;
  }
}

MarkovOptions small(int bins) {
  MarkovOptions o;
  o.bins = bins;
  o.refine_ratio = 0.0;  // the strata as given (the test of splitting sets it)
  return o;
}

ControllerTable certified_medium(const Config& c) {
  const DesignReport r = design(c, {1.279});
  EXPECT_TRUE(r.controllers.at(0).certified());
  return *r.controllers.at(0).table;
}

TEST(Markov, CertifiedTableHasNoFallAtScaleOneAndFiniteBoundsBeyond) {
  const Config c = paper_config();
  const ControllerTable table = certified_medium(c);
  MarkovOptions o = small(150);
  o.target = 1.279;
  const MarkovReport r = markov(c, table, o);
  EXPECT_EQ(r.fall_within_horizon_mean.upper, 0.0);  // exactly: no fall possible
  EXPECT_EQ(r.fall_per_step_steady.upper, 0.0);
  EXPECT_EQ(r.mean_steps_to_fall.lower, std::numeric_limits<double>::infinity());
  for (const MarkovBounds& b : r.fall_within_horizon) EXPECT_EQ(b.upper, 0.0);
  ASSERT_TRUE(r.goal_set);
  // Steps to the goal set: the goal's own bins need none, the rest at least one.
  EXPECT_GT(r.mean_steps_to_goal.lower, 0.0);
  // Twice the box it was designed for: falls become possible and are bounded.
  o.scale = 2.0;
  o.bins = 80;
  o.refine_depth = 1;
  o.speed_error_pieces = 4;
  o.angle_error_pieces = 3;
  o.leg_pieces = 2;
  const MarkovReport wide = markov(c, table, o);
  EXPECT_GT(wide.fall_within_horizon_mean.upper, 0.0);
  EXPECT_GT(wide.fall_within_horizon_mean.lower, 0.0);
  EXPECT_LE(wide.fall_within_horizon_mean.lower, wide.fall_within_horizon_mean.upper);
  EXPECT_TRUE(std::isfinite(wide.mean_steps_to_fall.lower));
  EXPECT_GE(wide.mean_steps_to_fall.lower, 1.0);
}

TEST(Markov, MonteCarloLiesInsideTheProvedBounds) {
  const Config c = paper_config();
  const ControllerTable table = constant_p6();
  for (MarkovTransitions transitions : {MarkovTransitions::linear, MarkovTransitions::boxes}) {
    SCOPED_TRACE(std::string(to_string(transitions)));
    MarkovOptions o = small(200);
    o.transitions = transitions;
    const MarkovReport r = markov(c, table, o);
    // ipwalk simulate's protocol, 10^4 runs of 1000 steps (about 10^7 steps).
    SimulateOptions s;
    s.runs = 10000;
    s.steps = 1000;
    s.seed = 7;
    const SimulationReport mc = simulate(c, table, s);
    const double p = static_cast<double>(mc.falls) / mc.runs;
    const MarkovBounds& b = r.fall_within_horizon_mean;
    EXPECT_GT(mc.falls, 100);  // resolvable by Monte Carlo
    EXPECT_LE(b.lower, p) << "proved lower bound above the Monte Carlo estimate";
    EXPECT_GE(b.upper, p) << "proved upper bound below the Monte Carlo estimate";
    EXPECT_LE(b.lower, b.estimate);
    EXPECT_LE(b.estimate, b.upper);
    // Per start speed: a start in the viable set [0.80, 2.56] never falls.
    for (std::size_t i = 0; i < r.speeds.size(); ++i)
      if (r.speeds[i] > 0.9) {
        EXPECT_EQ(r.fall_within_horizon[i].upper, 0.0) << r.speeds[i];
      }
    EXPECT_GT(r.fall_within_horizon.front().lower, 0.1);  // from standstill it may well fall
  }
}

TEST(Markov, MonteCarloOfAnNlpTableAtTwiceTheBoxLiesInsideTheBounds) {
  const Config c = paper_config();
  const ControllerTable table = *design_nlp(c, c.targets[2], 50).table();  // the paper's fast table
  MarkovOptions o = small(100);
  o.scale = 2.0;
  o.speed_error_pieces = 4;
  o.angle_error_pieces = 4;
  o.refine_depth = 1;
  const MarkovReport r = markov(c, table, o);
  EXPECT_EQ(r.leg_strata, o.leg_pieces);
  // Split until the bounds on the mean steps to a fall are within 3/4 of
  // their ratio, at most 12 strata: narrower, and still true.
  const double ratio = r.mean_steps_to_fall.upper / r.mean_steps_to_fall.lower;
  o.refine_ratio = 0.75 * ratio;
  o.max_leg_pieces = 12;
  const MarkovReport split = markov(c, table, o);
  const double split_ratio = split.mean_steps_to_fall.upper / split.mean_steps_to_fall.lower;
  EXPECT_GT(split.leg_strata, r.leg_strata);
  EXPECT_TRUE(split_ratio <= o.refine_ratio || split.leg_strata == o.max_leg_pieces) << split_ratio;
  EXPECT_LT(split_ratio, ratio);
  SimulateOptions s;
  s.runs = 4000;
  s.seed = 11;
  const SimulationReport mc = simulate(scaled(c, 2.0), table, s);  // 4 10^6 steps at most
  const double p = static_cast<double>(mc.falls) / mc.runs;
  EXPECT_GT(mc.falls, 100);
  EXPECT_LT(mc.falls, mc.runs);  // neither never nor always
  for (const MarkovReport* x : {&r, &split}) {
    SCOPED_TRACE(x->leg_strata);
    EXPECT_LE(x->fall_within_horizon_mean.lower, p);
    EXPECT_GE(x->fall_within_horizon_mean.upper, p);
    EXPECT_GT(x->fall_within_horizon_mean.lower, 0.0);
  }
}

TEST(Markov, TheSameWhateverTheThreadCount) {
  const Config c = paper_config();
  MarkovOptions o = small(60);
  o.distribution = MarkovDistribution::uniform;
  o.leg_pieces = 2;
  o.threads = 1;
  nlohmann::json a = to_json(markov(c, constant_p6(), o));
  o.threads = 2;
  nlohmann::json b = to_json(markov(c, constant_p6(), o));
  a.erase("seconds");
  b.erase("seconds");
  EXPECT_EQ(a, b);
  // paper, with each stratum's own proof and the strata split (at S = 2,
  // where the NLP table falls and the bounds are finite).
  const ControllerTable nlp = *design_nlp(c, c.targets[2], 50).table();
  o.distribution = MarkovDistribution::paper;
  o.scale = 2.0;
  o.refine_ratio = 1.01;
  o.max_leg_pieces = 4;
  const MarkovReport r1 = markov(c, nlp, o);
  o.threads = 1;
  const MarkovReport r2 = markov(c, nlp, o);
  EXPECT_EQ(r1.leg_strata, 4);
  EXPECT_EQ(r2.leg_strata, 4);
  nlohmann::json x = to_json(r1), y = to_json(r2);
  x.erase("seconds");
  y.erase("seconds");
  EXPECT_EQ(x, y);
}

TEST(Markov, JsonHasTheIssuesLayout) {
  const Config c = paper_config();
  MarkovOptions o = small(60);
  o.goal_set = Range{1.2, 2.4};
  const nlohmann::json j = to_json(markov(c, constant_p6(), o));
  for (const char* key : {"bins", "scale", "distribution", "speeds", "steps_to_fall", "steps_to_goal", "summary", "seconds"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j.size(), 8u);
  EXPECT_EQ(j["bins"], 60);
  EXPECT_EQ(j["distribution"], "paper");
  EXPECT_EQ(j["speeds"].size(), 60u);
  for (const char* key : {"steps_to_fall", "steps_to_goal"})
    for (const char* part : {"lower", "estimate", "upper"}) EXPECT_EQ(j[key][part].size(), 60u) << key << part;
  for (const char* key : {"mean_steps_to_fall", "fall_within_1000_steps", "fall_per_step_steady"})
    for (const char* part : {"lower", "estimate", "upper"}) EXPECT_TRUE(j["summary"][key].contains(part)) << key;
  // The viable set never falls: an infinite expectation is null.
  EXPECT_TRUE(j["summary"]["mean_steps_to_fall"]["upper"].is_null());
}

TEST(Markov, BadOptionsAreRefusedNamingTheOption) {
  const auto refused = [](MarkovOptions o, const std::string& needle) {
    try {
      check(o);
      ADD_FAILURE() << "accepted " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  MarkovOptions o;
  o.bins = 0;
  refused(o, "--bins");
  o.bins = -3;
  refused(o, "-3");
  o.bins = MarkovOptions::kMaxBins + 1;
  refused(o, "--bins");
  o = MarkovOptions{};
  o.scale = 0.0;
  refused(o, "--scale");
  o.scale = std::nan("");
  refused(o, "nan");
  o.scale = -1.0;
  refused(o, "--scale");
  o = MarkovOptions{};
  o.refine_ratio = 0.9;
  refused(o, "--refine-ratio");
  o.refine_ratio = std::numeric_limits<double>::infinity();
  refused(o, "inf");
  o = MarkovOptions{};
  o.max_leg_pieces = 0;
  refused(o, "--max-leg-pieces");
  EXPECT_THROW(markov_distribution_from_string("gauss"), InputError);
  EXPECT_EQ(markov_distribution_from_string("uniform"), MarkovDistribution::uniform);
}

TEST(MarkovRobustness, CurveAndLargestCertifiedScale) {
  const Config c = paper_config();
  RobustnessOptions o;
  o.scales = parse_scales("1:2:2");
  ASSERT_EQ(o.scales, (std::vector<double>{1.0, 2.0}));
  o.markov.bins = 40;
  o.markov.speed_error_pieces = 4;
  o.markov.angle_error_pieces = 3;
  o.markov.leg_pieces = 2;
  o.markov.refine_depth = 1;
  o.targets = {c.targets[1]};
  o.scale_max = 2.0;
  o.bisection_steps = 2;
  const RobustnessReport r = robustness(c, {{"constant", constant_p6()}}, o);
  ASSERT_EQ(r.tables.size(), 1u);
  ASSERT_EQ(r.tables[0].points.size(), 2u);
  // A wider box cannot make a fall less likely in the worst case here.
  EXPECT_GE(r.tables[0].points[1].fall_within_1000_steps.upper, r.tables[0].points[0].fall_within_1000_steps.lower);
  ASSERT_EQ(r.largest_certified_scale.size(), 1u);
  const CertifiedScale& s = r.largest_certified_scale[0];
  EXPECT_GE(s.scale, 1.0);  // design certifies the medium target at S = 1
  ASSERT_TRUE(s.table);
  const nlohmann::json j = to_json(r);
  EXPECT_EQ(j["tables"][0]["points"].size(), 2u);
  EXPECT_TRUE(j["tables"][0]["points"][0]["summary"].contains("fall_within_1000_steps"));
  EXPECT_EQ(j["largest_certified_scale"][0]["scale"], s.scale);
  for (const char* bad : {"1:3", "0:2:3", "2:1:3", "1:2:0", "1:2:x", "a:b:c"}) EXPECT_THROW(parse_scales(bad), InputError) << bad;
}

int run_cli(const std::string& args, std::string& out) {
  const std::string command = std::string(IPWALK_CLI) + " " + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  std::array<char, 4096> buf{};
  out.clear();
  while (std::fgets(buf.data(), buf.size(), pipe)) out += buf.data();
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(MarkovCli, BadInputExitsTwoNamingTheOptionAndValue) {
  const std::string files = source_path("grids/ranger-paper.yaml") + " " + source_path("grids/constant-p6-phi0.3.csv");
  std::string out;
  for (const auto& [args, needle] : std::vector<std::pair<std::string, std::string>>{
           {"--bins 0", "--bins"}, {"--bins -5", "-5"}, {"--bins 1000000", "1000000"}, {"--bins 2.5", "2.5"},
           {"--scale 0", "--scale"}, {"--scale nan", "nan"}, {"--scale -2", "-2"},
           {"--distribution gauss", "gauss"}, {"--transitions exact", "exact"},
           {"--linear-angle-pieces 0", "linear_angle_pieces"}, {"--linear-speed-pieces 65", "65"},
           {"--refine-ratio 0.5", "0.5"}, {"--refine-ratio nan", "--refine-ratio"}, {"--max-leg-pieces 0", "--max-leg-pieces"}}) {
    EXPECT_EQ(run_cli("markov " + files + " " + args, out), 2) << args << ": " << out;
    EXPECT_NE(out.find(needle), std::string::npos) << args << ": " << out;
  }
  EXPECT_EQ(run_cli("markov " + files + " --bins 40 --target 1.279", out), 0) << out;
  EXPECT_NE(out.find("fall within 1000 steps"), std::string::npos) << out;
}

}  // namespace
}  // namespace ipwalk
