#include "ipwalk/design.hpp"

#include <gtest/gtest.h>

#include "fixtures.hpp"
#include "ipwalk/simulate.hpp"

namespace ipwalk {
namespace {

/// The code's disturbances at a coarse resolution, so the test runs in well
/// under a second.
Config coarse(Config c) {
  c.engine = EngineSettings{128, 24, 32};
  c.verify_cells = 400;
  c.table_points = 30;
  return c;
}

TEST(Design, EveryTargetIsCertifiedAndTheTablesVerifyAgain) {
  const Config c = coarse(load_config(testing::source_path("grids/ranger-code.yaml")));
  const DesignReport report = design(c, {});
  ASSERT_EQ(report.controllers.size(), c.targets.size());
  for (const DesignedController& d : report.controllers) {
    EXPECT_TRUE(d.certificate.certified) << d.name << ": " << d.note;
    EXPECT_TRUE(d.certificate.max_steps_to_goal.has_value()) << d.name << ": every speed reaches the goal";
    EXPECT_GE(static_cast<int>(d.table.size()), c.table_points);
    // The exported table is the certified one: an independent verification
    // (other seed, other thread count) agrees.
    VerifyOptions o;
    o.cells = c.verify_cells;
    o.seed = 99;
    o.threads = 1;
    const VerifyReport again = verify(c, d.table, d.target, o);
    EXPECT_TRUE(again.certified) << d.name;
    ASSERT_TRUE(again.goal_set.has_value());
    EXPECT_LE((*again.goal_set)[0], d.target);
    EXPECT_GE((*again.goal_set)[1], d.target);
    // And the paper's Monte Carlo test sees no fall.
    const SimulationReport sim = simulate(c, d.table, {200, 200, 3, 0});
    EXPECT_EQ(sim.falls, 0) << d.name;
  }
}

TEST(Design, InsertsNodesWhereFewEvenNodesCannotBeCertified) {
  const Config c = coarse(load_config(testing::source_path("grids/ranger-code.yaml")));
  DesignOptions o;
  o.points = 5;  // far too few for these controllers
  const DesignReport report = design(c, {}, o);
  int inserted = 0;
  for (const DesignedController& d : report.controllers) {
    EXPECT_TRUE(d.certificate.certified) << d.name << ": " << d.note;
    EXPECT_TRUE(d.certificate.max_steps_to_goal.has_value()) << d.name;
    EXPECT_EQ(static_cast<int>(d.table.size()), d.even_points + d.inserted_points);
    inserted += d.inserted_points;
    // The exported table is the one the certificate is about.
    VerifyOptions v;
    v.cells = c.verify_cells;
    EXPECT_TRUE(verify(c, d.table, d.target, v).certified) << d.name;
  }
  EXPECT_GT(inserted, 0);
}

TEST(Design, ResultDoesNotDependOnThreadCount) {
  const Config c = coarse(load_config(testing::source_path("grids/ranger-code.yaml")));
  DesignOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const DesignReport a = design(c, {c.targets[1]}, one), b = design(c, {c.targets[1]}, two);
  EXPECT_EQ(a.controllers[0].table.speeds(), b.controllers[0].table.speeds());
  EXPECT_EQ(a.controllers[0].table.push_off(), b.controllers[0].table.push_off());
  EXPECT_EQ(a.controllers[0].table.step_angle(), b.controllers[0].table.step_angle());
}

TEST(Design, RejectsBadRequests) {
  const Config c = coarse(testing::paper_config());
  EXPECT_THROW(design(c, {5.0}), InputError);
  DesignOptions o;
  o.points = 1;
  EXPECT_THROW(design(c, {}, o), InputError);
}

TEST(Design, ExportedJsonCarriesTheCertificate) {
  const Config c = coarse(load_config(testing::source_path("grids/ranger-code.yaml")));
  const DesignReport report = design(c, {c.targets[0]});
  const nlohmann::json j = to_json(report.controllers[0], c);
  EXPECT_EQ(j["omega"].size(), report.controllers[0].table.size());
  EXPECT_EQ(j["certificate"]["certified"], true);
  EXPECT_EQ(j["certificate"]["steps_to_goal_per_node"].size(), j["omega"].size());
  EXPECT_TRUE(j["config"].contains("disturbance"));
  // The JSON is itself a readable table.
  EXPECT_EQ(table_from_json(j, "mem").push_off(), report.controllers[0].table.push_off());
  EXPECT_EQ(c_symbol("ranger-code-w0.639"), "ranger_code_w0_639");
}

}  // namespace
}  // namespace ipwalk
