#include "ipwalk/design.hpp"

#include <gtest/gtest.h>

#include "fixtures.hpp"
#include "ipwalk/simulate.hpp"

namespace ipwalk {
namespace {

Config code_config() { return load_config(testing::source_path("grids/ranger-code.yaml")); }

DesignOptions no_bound() {
  DesignOptions o;
  o.bound.reset();
  return o;
}

double width(const Range& r) { return r[1] - r[0]; }

TEST(Design, EveryTargetIsCertifiedWithinThreeStepsAndTheTablesVerifyAgain) {
  const Config c = code_config();
  const DesignReport report = design(c, {}, no_bound());
  ASSERT_EQ(report.controllers.size(), c.targets.size());
  for (const DesignedController& d : report.controllers) {
    ASSERT_TRUE(d.table.has_value()) << d.name << ": " << d.note;
    EXPECT_TRUE(d.certified()) << d.name << ": " << d.note;
    ASSERT_TRUE(d.certificate.max_steps_to_goal.has_value()) << d.name;
    EXPECT_LE(*d.certificate.max_steps_to_goal, 3) << d.name;
    EXPECT_LE(static_cast<int>(d.table->size()), c.engine.max_nodes);
    const Range goal = *d.certificate.goal_set;
    EXPECT_LE(goal[0], d.target);
    EXPECT_GE(goal[1], d.target);
    EXPECT_GT(goal[0], 0.0) << d.name << ": the goal set holds standstill";
    // The front: fewer steps cost width, and the chosen point is on it.
    for (std::size_t k = 1; k < d.front.size(); ++k) {
      EXPECT_GT(d.front[k].max_steps, d.front[k - 1].max_steps);
      EXPECT_LT(d.front[k].width, d.front[k - 1].width);
    }
    // The exported table is the certified one: an independent verification
    // (other seed, other thread count) agrees on everything.
    VerifyOptions o;
    o.seed = 99;
    o.threads = 1;
    const VerifyReport again = verify(c, *d.table, d.target, o);
    EXPECT_TRUE(again.certified) << d.name;
    EXPECT_EQ(again.goal_set, d.certificate.goal_set);
    EXPECT_EQ(again.max_steps_to_goal, d.certificate.max_steps_to_goal);
    // And the paper's Monte Carlo test sees no fall.
    const SimulationReport sim = simulate(c, *d.table, {200, 200, 3, 0});
    EXPECT_EQ(sim.falls, 0) << d.name;
  }
}

/// The table's smallest invariant interval around the target as dense
/// double-precision sampling sees it: the hull of next speeds, from the
/// target, of true speeds across the hull so far, measurements across
/// [w - dw, w + dw] and the corners and centre of D, grown until it stops.
Range sampled_goal_set(const Config& c, const ControllerTable& table, double target) {
  const Disturbance& d = c.disturbance;
  Range hull{target, target};
  for (int round = 0; round < 400; ++round) {
    Range next = hull;
    for (int i = 0; i <= 120; ++i) {
      const double w = hull[0] + (hull[1] - hull[0]) * i / 120;
      for (int j = 0; j <= 16; ++j) {
        const double measured = w + d.speed * (j / 8.0 - 1.0);
        const Control<double> u = table.at(measured);
        for (double sl : {-1.0, 0.0, 1.0})
          for (double sp : {-1.0, 1.0})
            for (double sa : {-1.0, 0.0, 1.0}) {
              const Step<double> s = step(w, u.push_off + sp * d.push_off, u.step_angle + sa * d.step_angle,
                                          c.walker.leg_length + sl * d.leg_length, c.walker);
              next = {std::min(next[0], s.speed_next), std::max(next[1], s.speed_next)};
            }
      }
    }
    if (next[0] > hull[0] - 1e-7 && next[1] < hull[1] + 1e-7) break;
    hull = next;
  }
  return hull;
}

// The certificate's goal set holds everything the table is seen to reach,
// and is within 0.005 rad/s of it: tight, not just sound.
TEST(Design, CertifiedGoalSetIsTheTablesOwnToFiveThousandths) {
  for (const char* grid : {"grids/ranger-code.yaml", "grids/ranger-paper.yaml"}) {
    const Config c = load_config(testing::source_path(grid));
    for (const DesignedController& d : design(c, {}, no_bound()).controllers) {
      ASSERT_TRUE(d.certified()) << d.name;
      const Range certified = *d.certificate.goal_set, sampled = sampled_goal_set(c, *d.table, d.target);
      EXPECT_LE(certified[0], sampled[0]) << d.name;
      EXPECT_GE(certified[1], sampled[1]) << d.name;
      EXPECT_LE(width(certified) - width(sampled), 0.005) << d.name << ": certified [" << certified[0] << ", "
                                                          << certified[1] << "], sampled [" << sampled[0] << ", "
                                                          << sampled[1] << "]";
    }
  }
}

TEST(Design, AnyFiniteStepCountBuysANarrowerGoal) {
  const Config c = code_config();
  DesignOptions any = no_bound();
  any.max_steps.reset();
  const double target = c.targets[1];
  const DesignedController three = design(c, {target}, no_bound()).controllers[0];
  const DesignedController narrow = design(c, {target}, any).controllers[0];
  ASSERT_TRUE(three.certified() && narrow.certified()) << three.note << " / " << narrow.note;
  EXPECT_LT(width(*narrow.certificate.goal_set), width(*three.certificate.goal_set));
  EXPECT_GT(*narrow.certificate.max_steps_to_goal, 3);
}

TEST(Design, ReportsAProvedLowerBoundBelowTheCertifiedWidth) {
  const Config c = code_config();
  const DesignedController d = design(c, {c.targets[0]}).controllers[0];
  ASSERT_TRUE(d.certified()) << d.note;
  ASSERT_TRUE(d.width_bound.has_value());
  EXPECT_GT(d.width_bound->bound, 0.0);
  EXPECT_LT(d.width_bound->bound, width(*d.certificate.goal_set));
  const nlohmann::json j = summary_json(d);
  EXPECT_NEAR(j["width_ratio"].get<double>(), width(*d.certificate.goal_set) / d.width_bound->bound, 1e-12);
  EXPECT_TRUE(j["front"].is_array());
  EXPECT_FALSE(j["front"].empty());
}

// A safe scale S: the table is proved fall-free under S x D by an
// independent verification and walks 0 falls in a Monte Carlo there, while
// the table designed without the margin is refuted under S x D (the margin is
// the design's doing); its goal set is still the one proved under D. Auto
// keeps a scale of its ladder within its cost.
TEST(Design, ASafeScaleIsProvedAndTheDesignWithoutOneLacksIt) {
  const Config c = code_config();
  const double target = c.targets[1], scale = 1.3;
  DesignOptions fixed = no_bound(), none = no_bound(), automatic = no_bound();
  fixed.safe_scale = scale;
  none.safe_scale = 1.0;
  for (DesignOptions* o : {&fixed, &none, &automatic}) o->steady_runs = 0;
  const DesignedController safe = design(c, {target}, fixed).controllers[0];
  const DesignedController plain = design(c, {target}, none).controllers[0];
  ASSERT_TRUE(safe.certified()) << safe.note;
  ASSERT_TRUE(plain.certified()) << plain.note;
  EXPECT_EQ(safe.safe_scale, scale);
  EXPECT_EQ(plain.safe_scale, 1.0);
  ASSERT_TRUE(safe.fall_free_scale.has_value());
  EXPECT_GE(*safe.fall_free_scale, scale);
  const VerifyReport at_scale = verify(scaled(c, scale), *safe.table, target);
  EXPECT_TRUE(at_scale.certified) << "not proved fall-free under " << scale << " x D";
  EXPECT_FALSE(verify(scaled(c, scale), *plain.table, target).certified);
  // The float header's table too, as a float robot evaluates it.
  ASSERT_TRUE(safe.float_table && safe.float_fall_free_scale);
  EXPECT_EQ(*safe.float_fall_free_scale, scale);
  EXPECT_TRUE(verify(scaled(c, scale), *safe.float_table, target).certified);
  EXPECT_LT(*plain.fall_free_scale, scale);
  const Range goal = *safe.certificate.goal_set;
  EXPECT_LE(goal[0], target);
  EXPECT_GE(goal[1], target);
  SimulateOptions mc;
  mc.runs = 400;
  mc.steps = 500;
  EXPECT_EQ(simulate(scaled(c, scale), *safe.table, mc).falls, 0);
  EXPECT_GT(simulate(scaled(c, scale), *plain.table, mc).falls, 0);
  const DesignedController chosen = design(c, {target}, automatic).controllers[0];
  ASSERT_TRUE(chosen.certified()) << chosen.note;
  const std::vector<double>& ladder = automatic.safe_scales;
  EXPECT_TRUE(std::find(ladder.begin(), ladder.end(), chosen.safe_scale) != ladder.end()) << chosen.safe_scale;
  EXPECT_LE(measure_of(*chosen.certificate.goal_set, target, GoalMeasure::radius),
            (1.0 + automatic.safe_scale_cost) * measure_of(*plain.certificate.goal_set, target, GoalMeasure::radius) + 1e-12);
  EXPECT_GE(*chosen.fall_free_scale, chosen.safe_scale);
  fixed.safe_scale = 0.5;
  EXPECT_THROW(design(c, {target}, fixed), InputError);
}

// Slope limits: the certified table keeps them (its slopes computed here from
// its nodes), a fresh verification certifies it again, and the design
// without them is steeper (the limits did something); its cost in radius is
// what the report says.
TEST(Design, SlopeLimitsAreKeptByTheCertifiedTable) {
  const Config c = code_config();
  DesignOptions limited = no_bound(), free = no_bound();
  for (DesignOptions* o : {&limited, &free}) {
    o->steady_runs = 0;
    o->safe_scale = 1.0;
  }
  limited.max_slope = SlopeLimits{40.0, 2.0};
  for (const double target : {c.targets[0], c.targets[2]}) {
    const DesignedController d = design(c, {target}, limited).controllers[0];
    const DesignedController f = design(c, {target}, free).controllers[0];
    ASSERT_TRUE(d.certified()) << d.note;
    ASSERT_TRUE(f.certified()) << f.note;
    double push = 0.0, angle = 0.0, push_free = 0.0;
    for (std::size_t k = 0; k + 1 < d.table->size(); ++k) {
      const double run = d.table->speeds()[k + 1] - d.table->speeds()[k];
      push = std::max(push, std::abs(d.table->push_off()[k + 1] - d.table->push_off()[k]) / run);
      angle = std::max(angle, std::abs(d.table->step_angle()[k + 1] - d.table->step_angle()[k]) / run);
    }
    for (std::size_t k = 0; k + 1 < f.table->size(); ++k) {
      const double run = f.table->speeds()[k + 1] - f.table->speeds()[k];
      push_free = std::max(push_free, std::abs(f.table->push_off()[k + 1] - f.table->push_off()[k]) / run);
    }
    EXPECT_LE(push, 40.0) << target;
    EXPECT_LE(angle, 2.0) << target;
    EXPECT_GT(push_free, 40.0) << target << ": the design without limits is as gentle";
    EXPECT_TRUE(verify(c, *d.table, target).certified) << target;
    EXPECT_EQ(summary_json(d)["steepest_slope"]["push_off"].get<double>(), d.table->steepest().push_off);
  }
  // Limits no table can keep (ramps wider than the speed range) are said at
  // once, not searched for ever.
  limited.max_slope = SlopeLimits{-1.0, std::nullopt};
  EXPECT_THROW(design(c, {c.targets[1]}, limited), InputError);
  limited.max_slope = SlopeLimits{1e-6, 1e-6};
  const DesignedController none = design(c, {c.targets[1]}, limited).controllers[0];
  EXPECT_FALSE(none.table.has_value());
  EXPECT_NE(none.note.find("slope limits"), std::string::npos) << none.note;
}

TEST(Design, ResultDoesNotDependOnThreadCount) {
  const Config c = code_config();
  DesignOptions one = no_bound(), two = no_bound();
  one.threads = 1;
  two.threads = 2;
  const DesignReport a = design(c, {c.targets[1], c.targets[2]}, one), b = design(c, {c.targets[1], c.targets[2]}, two);
  for (std::size_t k = 0; k < 2; ++k) {
    ASSERT_TRUE(a.controllers[k].table && b.controllers[k].table);
    EXPECT_EQ(a.controllers[k].table->speeds(), b.controllers[k].table->speeds());
    EXPECT_EQ(a.controllers[k].table->push_off(), b.controllers[k].table->push_off());
    EXPECT_EQ(a.controllers[k].table->step_angle(), b.controllers[k].table->step_angle());
  }
}

TEST(Design, RejectsBadRequests) {
  const Config c = code_config();
  EXPECT_THROW(design(c, {5.0}), InputError);
  DesignOptions o;
  o.max_steps = 0;
  EXPECT_THROW(design(c, {}, o), InputError);
  DesignOptions nodes;
  nodes.max_nodes = 2;
  EXPECT_THROW(design(c, {}, nodes), InputError);
}

TEST(Design, TooFewNodesIsSaidNotHidden) {
  const Config c = code_config();
  DesignOptions o = no_bound();
  o.max_nodes = 4;  // far too few for these controllers
  const DesignedController d = design(c, {c.targets[1]}, o).controllers[0];
  EXPECT_FALSE(d.certified());
  EXPECT_FALSE(d.note.empty());
}

// Issue 7, item 13: the time limit stops the engine between its stages, not
// only the verifier: the controller is then unknown (no table, said so).
TEST(Design, TheTimeLimitStopsTheEngineWithUnknown) {
  const Config c = code_config();
  DesignOptions o;  // with the proved bound
  o.time_limit = 1e-9;
  const DesignReport r = design(c, {}, o);
  ASSERT_EQ(r.controllers.size(), c.targets.size());
  for (const DesignedController& d : r.controllers) {
    EXPECT_TRUE(d.timed_out) << d.name;
    EXPECT_FALSE(d.certified()) << d.name;
    EXPECT_FALSE(d.table) << d.name;
    EXPECT_NE(d.note.find("time limit"), std::string::npos) << d.note;
    ASSERT_TRUE(d.width_bound);
    EXPECT_TRUE(d.width_bound->timed_out);
  }
}

TEST(Design, ExportedJsonCarriesTheCertificateAndTheFront) {
  const Config c = code_config();
  const DesignedController d = design(c, {c.targets[0]}, no_bound()).controllers[0];
  ASSERT_TRUE(d.table.has_value());
  const nlohmann::json j = to_json(d, c);
  EXPECT_EQ(j["omega"].size(), d.table->size());
  EXPECT_EQ(j["certificate"]["certified"], true);
  EXPECT_EQ(j["certificate"]["steps_to_goal_per_node"].size(), j["omega"].size());
  EXPECT_TRUE(j["config"].contains("disturbance"));
  EXPECT_EQ(j["design"]["front"].size(), d.front.size());
  // The JSON is itself a readable table.
  EXPECT_EQ(table_from_json(j, "mem").push_off(), d.table->push_off());
  EXPECT_EQ(c_symbol("ranger-code-w0.639"), "ranger_code_w0_639");
}

}  // namespace
}  // namespace ipwalk
