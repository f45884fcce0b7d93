#include "ipwalk/verify.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <random>

#include <gtest/gtest.h>

#if defined(__SSE2__)
#include <xmmintrin.h>
#endif

#include "fixtures.hpp"
#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/nlp.hpp"
#include "ipwalk/simulate.hpp"

namespace ipwalk {
namespace {

using testing::conservative_config;
using testing::constant_table;
using testing::deadbeat_table;
using testing::paper_config;

VerifyOptions quick(int cells) {
  VerifyOptions o;
  o.cells = cells;
  return o;
}

/// Independent replay: recompute the step from the reported values alone and
/// check that they are inside D around the table's own commands.
void expect_real_counterexample(const Config& c, const ControllerTable& table, const Counterexample& x) {
  const Disturbance& d = c.disturbance;
  const Control<double> u = table.at(x.speed_measured);
  EXPECT_GE(x.speed, 0.0);
  EXPECT_LE(std::abs(x.speed_measured - x.speed), d.speed * (1 + 1e-12));
  EXPECT_LE(std::abs(x.push_off - u.push_off), d.push_off * (1 + 1e-12));
  EXPECT_LE(std::abs(x.step_angle - u.step_angle), d.step_angle * (1 + 1e-12));
  EXPECT_LE(std::abs(x.leg_length - c.walker.leg_length), d.leg_length * (1 + 1e-12));
  const Step<double> s = step(x.speed, x.push_off, x.step_angle, x.leg_length, c.walker);
  EXPECT_LE(s.margins[static_cast<std::size_t>(x.mode)], 0.0) << to_string(x.mode);
  EXPECT_TRUE(replay_fails(c, table, x));
}

// Issue 7, item 1: in exact arithmetic this table commands p = 3.548,
// phi = 0.1874 over the whole speed range, which falls (heel strike at
// standstill). Finite spans far outside the range must not hide it.
// verify refuses to run where subnormals are flushed to zero: no report
// (certified or not) comes out of an unsound environment.
TEST(Verify, RefusesToRunWhereSubnormalsAreFlushed) {
#if defined(__SSE2__)
  const Config c = conservative_config();
  const ControllerTable table = constant_table(c, 6.0, 0.3);
  const unsigned int saved = _mm_getcsr();
  bool refused = false;
  _mm_setcsr(saved | 0x8040u);  // FTZ and DAZ
  try {
    (void)verify(c, table, c.targets[0]);
  } catch (const FloatingPointEnvironmentError&) {
    refused = true;
  }
  _mm_setcsr(saved);
  EXPECT_TRUE(refused);
  EXPECT_NO_THROW((void)verify(c, table, c.targets[0]));
#else
  GTEST_SKIP() << "no SSE control register on this CPU";
#endif
}

TEST(Verify, FarOutNodesDoNotHideAFall) {
  const Config c = paper_config();
  for (double far : {1e307, 1e250, 1e100}) {
    const ControllerTable t({-far, far}, {7.096113609688055, 0.0}, {0.37476582363448235, 0.0});
    const VerifyReport r = verify(c, t, 1.2786711852544423, quick(100));
    EXPECT_FALSE(r.certified) << far;
    EXPECT_LT(r.safe_fraction, 1.0) << far;
    for (const Counterexample& x : r.counterexamples) expect_real_counterexample(c, t, x);
  }
}

TEST(Verify, ConstantControlIsRefutedWithReplayableCounterexamples) {
  const Config c = paper_config();
  const ControllerTable table = constant_table(c, 6.0, 0.3);
  const VerifyReport r = verify(c, table, c.targets[1], quick(200));
  EXPECT_FALSE(r.certified);
  EXPECT_GT(r.fails_fraction, 0.1);
  ASSERT_FALSE(r.counterexamples.empty());
  for (const Counterexample& x : r.counterexamples) expect_real_counterexample(c, table, x);
  std::size_t failing_cells = 0;
  for (const CellResult& cell : r.cells) failing_cells += cell.status == CellStatus::fails;
  EXPECT_EQ(failing_cells, r.counterexamples.size());
}

TEST(Verify, ConservativeSetupIsCertified) {
  const Config c = conservative_config();
  const double target = c.targets[1];
  const ControllerTable table = deadbeat_table(c, target, 0.25, 40);
  // Dense sampling first: the table is safe with margin.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(-1.0, 1.0), speed(0.0, c.limits.speed_max);
  double least = 1e9;
  for (int i = 0; i < 200000; ++i) {
    const DisturbanceSample<double> d{c.disturbance.leg_length * unit(rng), c.disturbance.push_off * unit(rng),
                                      c.disturbance.step_angle * unit(rng), c.disturbance.speed * unit(rng)};
    const double w = speed(rng);
    const Step<double> s = closed_loop_step(table, c.walker, w + 0.0, d);
    for (double m : s.margins) least = std::min(least, m);
  }
  ASSERT_GT(least, 0.05) << "fixture is not safe with margin";

  const VerifyReport r = verify(c, table, target, quick(1000));
  EXPECT_TRUE(r.certified);
  EXPECT_DOUBLE_EQ(r.safe_fraction, 1.0);
  EXPECT_TRUE(r.counterexamples.empty());
  ASSERT_TRUE(r.goal_set.has_value());
  EXPECT_LE((*r.goal_set)[0], target);
  EXPECT_GE((*r.goal_set)[1], target);
  EXPECT_LT((*r.goal_set)[1] - (*r.goal_set)[0], 0.2);
  ASSERT_TRUE(r.max_steps_to_goal.has_value());
  EXPECT_GE(*r.max_steps_to_goal, 1);
  ASSERT_EQ(r.viable_set.size(), 1u);
  EXPECT_EQ(r.viable_set[0][0], 0.0);
  EXPECT_EQ(r.viable_set[0][1], c.limits.speed_max);
}

// The fall-free proof beyond D agrees with the verifier where it says yes,
// and tries to break it: at each scale it proves, 2*10^5 random true speeds
// and disturbances of that scale x D step in double without a fall and stay
// in [0, speed_max]; at some scale it must say no (the table is not safe for
// any D), and the verifier does not certify there either. fall_free_scale
// returns a scale it proves.
TEST(Verify, FallFreeBeyondDIsProvedOnlyWhereNoStepFalls) {
  const Config c = conservative_config();
  const double target = c.targets[1];
  const ControllerTable table = deadbeat_table(c, target, 0.25, 40);
  bool refused = false;
  for (const double scale : {1.0, 2.0, 4.0, 8.0, 16.0, 32.0}) {
    const Config big = scaled(c, scale);
    const bool proved = proved_fall_free(big, table, quick(1000));
    if (!proved) {
      refused = true;
      EXPECT_FALSE(verify(big, table, target, quick(1000)).certified) << scale;
      continue;
    }
    EXPECT_TRUE(verify(big, table, target, quick(1000)).certified) << scale;
    std::mt19937_64 rng(static_cast<std::uint64_t>(scale * 100));
    std::uniform_real_distribution<double> unit(-1.0, 1.0), speed(0.0, c.limits.speed_max);
    const Disturbance& d = big.disturbance;
    for (int i = 0; i < 200000; ++i) {
      const DisturbanceSample<double> x{d.leg_length * unit(rng), d.push_off * unit(rng), d.step_angle * unit(rng),
                                        d.speed * unit(rng)};
      const double w = speed(rng);
      const Step<double> s = closed_loop_step(table, c.walker, w, x);
      ASSERT_FALSE(first_failure(s)) << "scale " << scale << " speed " << w;
      ASSERT_LE(s.speed_next, c.limits.speed_max) << "scale " << scale << " speed " << w;
    }
  }
  EXPECT_TRUE(refused) << "no scale refused: the check cannot fail";
  const double s = fall_free_scale(c, table, quick(1000), 32.0, 6);
  EXPECT_GE(s, 1.0);
  EXPECT_TRUE(proved_fall_free(scaled(c, s), table, quick(1000)));
  // A bracket of one scale: that scale, proved.
  EXPECT_EQ(fall_free_scale(c, table, quick(1000), 2.0, 6, 2.0), 2.0);
}

// Soundness of the cell enclosures: random true speeds in a cell and random
// disturbances in D never leave the next-speed enclosure, and never fall in
// a cell proved fall-free.
TEST(Verify, CellEnclosuresContainSampledClosedLoopSteps) {
  const Config c = paper_config();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const std::vector<ControllerTable> tables = {constant_table(c, 6.0, 0.3), deadbeat_table(c, c.targets[0], 0.3, 25),
                                               deadbeat_table(c, c.targets[2], 0.35, 50)};
  long long checked = 0;
  for (const ControllerTable& table : tables) {
    for (int k = 0; k < 150; ++k) {
      const double width = c.limits.speed_max / 1000.0 * (1 + 20 * unit(rng));
      const double lo = (c.limits.speed_max - width) * unit(rng), hi = lo + width;
      const CellEnclosure e = enclose_cell(c, table, lo, hi);
      for (int s = 0; s < 400; ++s) {
        const double w = lo + (hi - lo) * unit(rng);
        const auto sym = [&](double h) { return h * (2 * unit(rng) - 1); };
        const Disturbance& d = c.disturbance;
        const Step<double> st = closed_loop_step(
            table, c.walker, w, DisturbanceSample<double>{sym(d.leg_length), sym(d.push_off), sym(d.step_angle), sym(d.speed)});
        const bool falls = first_failure(st).has_value();
        if (e.fall_free) {
          ASSERT_FALSE(falls) << "cell [" << lo << ", " << hi << "]";
        }
        if (!falls) {
          ASSERT_GE(st.speed_next, e.next_lo);
          ASSERT_LE(st.speed_next, e.next_hi);
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 50000);
}

// Safe at every grid point, unsafe in between: a large push-off with a long
// step at 1.0 rad/s, no push-off with a tiny step at 1.1 rad/s. The blend
// halfway breaks eq. 5. The paper's check looks at grid points only and sees
// no fall; the certificate covers the interpolation and refutes it there.
TEST(Verify, RefutesATableThatOnlyFailsBetweenItsNodes) {
  const Config c = conservative_config();
  const ControllerTable table({0.0, 1.0, 1.1, c.limits.speed_max}, {12.0, 12.0, 0.0, 0.0}, {0.4, 0.4, 0.03, 0.03});
  const PaperCheck at_nodes = paper_check(c, table, c.targets[1], 500);
  EXPECT_FALSE(at_nodes.falls);
  const VerifyReport r = verify(c, table, c.targets[1], quick(500));
  EXPECT_FALSE(r.certified);
  ASSERT_FALSE(r.counterexamples.empty());
  bool between = false;
  for (const Counterexample& x : r.counterexamples) {
    expect_real_counterexample(c, table, x);
    between = between || (x.speed_measured > 1.0 + 0.01 && x.speed_measured < 1.1 - 0.01);
  }
  EXPECT_TRUE(between) << "a counterexample measured strictly between the nodes";
}

TEST(Verify, ResultDoesNotDependOnThreadCount) {
  const Config c = paper_config();
  const ControllerTable table = constant_table(c, 6.0, 0.3);
  VerifyOptions one = quick(150), two = quick(150);
  one.threads = 1;
  two.threads = 2;
  nlohmann::json a = to_json(verify(c, table, c.targets[1], one));
  nlohmann::json b = to_json(verify(c, table, c.targets[1], two));
  a.erase("seconds");
  b.erase("seconds");
  EXPECT_EQ(a, b);
}

TEST(Verify, JsonHasTheDocumentedKeys) {
  const Config c = conservative_config();
  const nlohmann::json j = to_json(verify(c, deadbeat_table(c, c.targets[1], 0.25, 40), c.targets[1], quick(100)));
  for (const char* key : {"certified", "target", "disturbance", "cells", "viable_set", "goal_set", "max_steps_to_goal",
                          "counterexamples", "paper_check"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  for (const char* key : {"leg_length", "push_off", "step_angle", "speed"}) EXPECT_TRUE(j["disturbance"].contains(key)) << key;
  // 100 cells, the ones at the goal set's edges split finer: they still tile [0, speed_max].
  ASSERT_GE(j["cells"].size(), 100u);
  EXPECT_EQ(j["cells"].front()["lo"], 0.0);
  EXPECT_EQ(j["cells"].back()["hi"], c.limits.speed_max);
  for (std::size_t i = 1; i < j["cells"].size(); ++i) EXPECT_EQ(j["cells"][i]["lo"], j["cells"][i - 1]["hi"]);
  for (const char* key : {"lo", "hi", "status", "next"}) EXPECT_TRUE(j["cells"][0].contains(key)) << key;
  EXPECT_EQ(j["cells"][0]["status"], "safe");
}

TEST(Verify, RejectsTargetsOutsideTheRange) {
  const Config c = paper_config();
  EXPECT_THROW(verify(c, constant_table(c, 6.0, 0.3), -0.1, quick(10)), InputError);
  EXPECT_THROW(verify(c, constant_table(c, 6.0, 0.3), 9.0, quick(10)), InputError);
}

// Issue 7, item 13 (the time limit): stopping early leaves cells unknown and
// never certifies; without the limit the same table is certified.
TEST(Verify, TimeLimitLeavesCellsUnknownNeverWrong) {
  const Config c = conservative_config();
  const ControllerTable table = deadbeat_table(c, c.targets[1], 0.25, 40);
  VerifyOptions o = quick(200);
  const VerifyReport full = verify(c, table, c.targets[1], o);
  ASSERT_TRUE(full.certified);
  EXPECT_FALSE(full.timed_out);
  o.time_limit = 1e-9;
  const VerifyReport cut = verify(c, table, c.targets[1], o);
  EXPECT_FALSE(cut.certified);
  EXPECT_TRUE(cut.timed_out);
  EXPECT_GT(cut.unknown_fraction, 0.5);
  EXPECT_EQ(cut.fails_fraction, 0.0);
  EXPECT_TRUE(cut.counterexamples.empty());
  o.time_limit = 1e6;
  EXPECT_TRUE(verify(c, table, c.targets[1], o).certified);
  o.time_limit = -1.0;
  EXPECT_THROW(verify(c, table, c.targets[1], o), InputError);
}

// ------------------------------------------- randomised soundness campaign

/// A random but valid config: the paper's walker rescaled, errors from a
/// small share of Table I's up to all of it.
Config random_config(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Config c = paper_config();
  c.walker.mass *= 0.5 + 1.5 * u(rng);
  c.walker.leg_length *= 0.8 + 0.4 * u(rng);
  c.walker.gravity *= 0.9 + 0.2 * u(rng);
  const double l = c.walker.leg_length, g = c.walker.gravity;
  c.limits.speed_max = 0.8 * std::sqrt(g / l);
  c.limits.push_off_max = 0.4 * c.walker.mass * std::sqrt(g * l);
  c.limits.step_angle_max = 0.35 + 0.25 * u(rng);
  const double share = u(rng) < 0.5 ? 0.002 + 0.02 * u(rng) : 0.05 * u(rng);
  c.disturbance = {share * l, share * c.limits.push_off_max, share * c.limits.step_angle_max, share * c.limits.speed_max};
  validate(c, "random config");
  return c;
}

/// Random tables of five kinds: a deadbeat ramp, the same with jagged noise,
/// few smooth nodes, many nodes held at the actuator limits in places, and
/// uneven node spacings reaching beyond the speed range.
ControllerTable random_table(const Config& c, std::mt19937_64& rng, int kind) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double pmax = c.limits.push_off_max, amax = c.limits.step_angle_max, smax = c.limits.speed_max;
  const double target = smax * (0.25 + 0.5 * u(rng)), angle = amax * (0.4 + 0.5 * u(rng));
  const int nodes = kind == 2 ? 2 + static_cast<int>(4 * u(rng)) : 5 + static_cast<int>(kind == 3 ? 195 * u(rng) : 45 * u(rng));
  const ControllerTable base = testing::deadbeat_table(c, target, angle, std::max(nodes, 2));
  std::vector<double> speeds = base.speeds(), push = base.push_off(), phi = base.step_angle();
  if (kind == 4) {  // uneven spacing, ends outside [0, speed_max]
    double x = -0.3 * u(rng);
    for (double& s : speeds) s = (x += (smax + 0.6) / static_cast<double>(speeds.size()) * (0.2 + 1.6 * u(rng)));
  }
  for (std::size_t k = 0; k < push.size(); ++k) {
    const double noise = kind == 1 || kind == 3 ? 0.1 : kind == 2 ? 0.02 : 0.0;
    push[k] = std::clamp(push[k] * (1.0 + noise * (2.0 * u(rng) - 1.0)), 0.0, pmax);
    phi[k] = std::clamp(phi[k] + noise * amax * (2.0 * u(rng) - 1.0), 0.0, amax);
    if (kind == 3 && u(rng) < 0.1) push[k] = u(rng) < 0.5 ? 0.0 : pmax;  // actuator edges
    if (kind == 3 && u(rng) < 0.05) phi[k] = amax;
  }
  return ControllerTable(speeds, push, phi);
}

/// Dense double-precision sampling of a certified table: measured speeds at
/// every node, between nodes and at random, true speeds at the ends of the
/// sensing error and inside, every corner of D and random points of it.
/// Returns the number of sampled steps that fall or leave [0, speed_max].
long long sampled_falls(const Config& c, const ControllerTable& t, std::mt19937_64& rng, int random_measurements) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Disturbance& d = c.disturbance;
  const double smax = c.limits.speed_max;
  std::vector<double> measured;
  for (std::size_t k = 0; k < t.size(); ++k) {
    measured.push_back(t.speeds()[k]);
    if (k + 1 < t.size()) measured.push_back(0.5 * (t.speeds()[k] + t.speeds()[k + 1]));
  }
  for (int i = 0; i < random_measurements; ++i) measured.push_back(-d.speed + (smax + 2 * d.speed) * 0.5 * (1 + u(rng)));
  long long bad = 0;
  for (double y : measured) {
    const Control<double> command = t.at(y);
    for (double ew : {-1.0, 1.0, u(rng)}) {
      const double w = y - ew * d.speed;  // the true speed behind the measurement
      if (w < 0.0 || w > smax) continue;
      for (int corner = 0; corner < 17; ++corner) {
        const auto side = [&](int bit) { return corner == 16 ? u(rng) : ((corner >> bit) & 1 ? 1.0 : -1.0); };
        const Step<double> s = step(w, command.push_off + side(0) * d.push_off, command.step_angle + side(1) * d.step_angle,
                                    c.walker.leg_length + side(2) * d.leg_length, c.walker);
        if (first_failure(s) || !(s.speed_next >= 0.0 && s.speed_next <= smax)) ++bad;
      }
    }
  }
  return bad;
}

// Issue 7, item 15: every table the verifier certifies, among random tables
// on random configs, is sampled densely and never falls. Seeded; the count
// of tables is IPWALK_SOUNDNESS_TABLES (tools/soundness.sh runs a large one).
TEST(Verify, RandomCertifiedTablesNeverFallWhenSampledDensely) {
  const char* env = std::getenv("IPWALK_SOUNDNESS_TABLES");
  const int tables = env ? std::max(1, std::atoi(env)) : 15;
  const char* seed_env = std::getenv("IPWALK_SOUNDNESS_SEED");
  const std::uint64_t seed = seed_env ? std::strtoull(seed_env, nullptr, 10) : 7;
  int certified = 0;
  long long samples_bad = 0;
  for (int i = 0; i < tables; ++i) {
    std::mt19937_64 rng(detail::stream_seed(seed, static_cast<std::uint64_t>(i)));  // table i alone reproduces
    const Config c = random_config(rng);
    const ControllerTable t = random_table(c, rng, i % 5);
    VerifyOptions o = quick(60 + static_cast<int>(rng() % 100));
    o.search = false;
    const VerifyReport r = verify(c, t, 0.5 * c.limits.speed_max, o);
    if (!r.certified) continue;
    ++certified;
    const long long bad = sampled_falls(c, t, rng, 2000);
    EXPECT_EQ(bad, 0) << "table " << i << " (kind " << i % 5 << ") certified, yet " << bad << " sampled steps fall";
    samples_bad += bad;
  }
  // The campaign means something only if some random tables certify.
  EXPECT_GE(certified, tables / 10) << certified << " of " << tables << " certified";
  std::printf("soundness: %d of %d random tables certified, %lld sampled steps fell\n", certified, tables, samples_bad);
}

}  // namespace
}  // namespace ipwalk
