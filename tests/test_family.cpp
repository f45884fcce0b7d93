// The family of controllers and its switching matrix: each entry against an
// independent forward set iteration on the member's certified cells and
// against dense double-precision simulation of the switch; the re-proof of a
// family file, and what it refuses; the exports for a robot.
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fixtures.hpp"
#include "ipwalk/family.hpp"

namespace ipwalk {
namespace {

using testing::source_path;

Config code_config() { return load_config(source_path("grids/ranger-code.yaml")); }

/// One small family, designed once for the whole file.
const Family& small_family() {
  static const Family f = design_family(code_config(), parse_target_range("0.6:1.9:4", code_config()));
  return f;
}

std::filesystem::path temp_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("ipwalk-family-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir;
}

TEST(Family, TargetRangesAreParsedAndBadOnesNamed) {
  const Config c = code_config();
  const std::vector<double> t = parse_target_range("0.3:2.2:16", c);
  ASSERT_EQ(t.size(), 16u);
  EXPECT_DOUBLE_EQ(t.front(), 0.3);
  EXPECT_DOUBLE_EQ(t.back(), 2.2);
  EXPECT_NEAR(t[1] - t[0], 1.9 / 15, 1e-12);
  for (const std::string bad : {"0.3:2.2", "0.3:2.2:16:1", "a:2.2:4", "0.3:2.2:x", "2.2:0.3:4", "0.3:9:4", "-1:2:4",
                                "0.3:2.2:1", "0.3:2.2:2.5", "0.3:2.2:300", "nan:2:4", "0.3:inf:4", ":2:4"}) {
    try {
      parse_target_range(bad, c);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("'" + bad + "'"), std::string::npos) << e.what();
    }
  }
}

TEST(Family, EveryMemberCertifiedAndEverySwitchProved) {
  const Family& f = small_family();
  ASSERT_EQ(f.members.size(), 4u);
  EXPECT_TRUE(f.complete());
  for (std::size_t i = 0; i < f.members.size(); ++i) {
    EXPECT_TRUE(f.members[i].design.certified()) << f.members[i].design.name << ": " << f.members[i].design.note;
    EXPECT_EQ(f.steps[i][i], 0);
    EXPECT_TRUE(holds_nodes(f.speeds, *f.members[i].design.table));
  }
  EXPECT_LE(f.resampling_error, 1e-12);
  EXPECT_GT(f.designed_under.push_off, f.config.disturbance.push_off);
}

// Each member's margin beyond D holds for the table a robot runs (the
// sampled one): proved fall-free under its fall_free_scale x D directly, and
// the JSON says so.
TEST(Family, EveryMembersMarginHoldsForItsSampledTable) {
  const Family& f = small_family();
  const nlohmann::json j = to_json(f);
  for (std::size_t i = 0; i < f.members.size(); ++i) {
    const DesignedController& d = f.members[i].design;
    ASSERT_TRUE(d.fall_free_scale.has_value()) << d.name;
    EXPECT_GE(*d.fall_free_scale, d.safe_scale) << d.name;
    EXPECT_TRUE(proved_fall_free(scaled(f.config, *d.fall_free_scale), f.members[i].sampled)) << d.name;
    EXPECT_EQ(j["members"][i]["fall_free_scale"].get<double>(), *d.fall_free_scale);
    EXPECT_EQ(j["members"][i]["safe_scale"].get<double>(), d.safe_scale);
  }
}

/// Worst-case steps from the cells meeting `from` into the goal cells of
/// `r`, by forward set iteration (no value function): the reachable cells
/// after t steps, until every one lies in the goal. nullopt: not in 200 steps
/// or a possible fall.
std::optional<int> forward_steps(const VerifyReport& r, const Range& from) {
  const auto meets = [](const CellResult& c, double lo, double hi) { return c.lo < hi && c.hi > lo; };
  const Range goal = *r.goal_set;
  std::vector<bool> reach(r.cells.size());
  for (std::size_t k = 0; k < r.cells.size(); ++k) reach[k] = meets(r.cells[k], from[0], from[1]);
  for (int t = 0; t <= 200; ++t) {
    bool all_in_goal = true;
    std::vector<bool> next(r.cells.size(), false);
    for (std::size_t k = 0; k < r.cells.size(); ++k) {
      if (!reach[k]) continue;
      const CellResult& c = r.cells[k];
      if (c.status != CellStatus::safe) return std::nullopt;
      all_in_goal = all_in_goal && c.lo >= goal[0] && c.hi <= goal[1];
      for (std::size_t m = 0; m < r.cells.size(); ++m) next[m] = next[m] || meets(r.cells[m], c.next_lo, c.next_hi);
    }
    if (all_in_goal) return t;
    reach = next;
  }
  return std::nullopt;
}

TEST(Family, MatrixEqualsForwardSetIterationOnTheCertifiedCells) {
  const Family& f = small_family();
  for (std::size_t i = 0; i < f.members.size(); ++i) {
    for (std::size_t j = 0; j < f.members.size(); ++j) {
      const VerifyReport& r = f.members[j].design.certificate;
      EXPECT_EQ(f.steps[i][j], forward_steps(r, *f.members[i].design.certificate.goal_set)) << i << " -> " << j;
    }
  }
}

TEST(Family, DenseSimulationOfEverySwitchNeverFallsAndArrivesInTime) {
  // The robot's tables (sampled on the common grid) under D, in double
  // precision: starts across member i's goal set, errors at the corners of D
  // and at random inside it, every step.
  const Family& f = small_family();
  const Config& c = f.config;
  const Disturbance& d = c.disturbance;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const auto error = [&](double half, int run, int bit) { return run % 4 == 0 ? half * unit(rng) : ((run >> bit) & 1 ? half : -half); };
  long steps = 0;
  for (std::size_t i = 0; i < f.members.size(); ++i) {
    const Range g = *f.members[i].design.certificate.goal_set;
    for (std::size_t j = 0; j < f.members.size(); ++j) {
      const int proved = *f.steps[i][j];
      const Range goal = *f.members[j].design.certificate.goal_set;
      const ControllerTable& table = f.members[j].sampled;
      for (int s = 0; s <= 40; ++s) {
        for (int run = 0; run < 64; ++run) {
          double w = g[0] + (g[1] - g[0]) * s / 40.0;
          const double leg = c.walker.leg_length + error(d.leg_length, run, 5);
          for (int k = 0; k < proved + 4; ++k, ++steps) {
            const double measured = w + error(d.speed, run + k, 1);
            const Control<double> u = table.at(measured);
            const Step<double> st = step(w, u.push_off + error(d.push_off, run + 3 * k, 2),
                                         u.step_angle + error(d.step_angle, run + 5 * k, 3), leg, c.walker);
            ASSERT_FALSE(first_failure(st)) << "falls switching " << i << " -> " << j << " from " << g[0] + (g[1] - g[0]) * s / 40.0;
            w = st.speed_next;
            if (k + 1 >= proved) {
              ASSERT_TRUE(w >= goal[0] && w <= goal[1])
                  << "switch " << i << " -> " << j << ": speed " << w << " outside " << goal[0] << ", " << goal[1]
                  << " after " << k + 1 << " steps, proved " << proved;
            }
          }
        }
      }
    }
  }
  EXPECT_GT(steps, 100000);
}

TEST(Family, SampledTablesStayWithinTheProvedResamplingError) {
  const Family& f = small_family();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> speed(-0.1, f.config.limits.speed_max + 0.1);
  for (const FamilyMember& m : f.members) {
    for (int k = 0; k < 20000; ++k) {
      const double y = speed(rng);
      const Control<double> a = m.sampled.at(y), b = m.design.table->at(y);
      ASSERT_LE(std::abs(a.push_off - b.push_off), f.resampling_error) << m.design.name << " at " << y;
      ASSERT_LE(std::abs(a.step_angle - b.step_angle), f.resampling_error) << m.design.name << " at " << y;
    }
  }
}

TEST(Family, FamilyFileIsReprovedAndTamperingIsCaught) {
  const Family& f = small_family();
  const nlohmann::json j = to_json(f);
  const FamilyCheck ok = verify_family(f.config, j, "family.json");
  EXPECT_TRUE(ok.confirmed()) << (ok.problems.empty() ? "" : ok.problems.front());
  EXPECT_EQ(ok.steps, f.steps);

  // A claimed entry one step better than proved.
  nlohmann::json fewer = j;
  std::size_t from = 0, to = 0;
  for (std::size_t a = 0; a < f.steps.size(); ++a)
    for (std::size_t b = 0; b < f.steps.size(); ++b)
      if (f.steps[a][b] > 0) from = a, to = b;
  fewer["switching"]["steps"][from][to] = *f.steps[from][to] - 1;
  const FamilyCheck c1 = verify_family(f.config, fewer, "family.json");
  ASSERT_EQ(c1.problems.size(), 1u);
  EXPECT_NE(c1.problems[0].find("switching.steps[" + std::to_string(from) + "][" + std::to_string(to) + "]"), std::string::npos);

  // A goal set claimed narrower than any invariant one.
  nlohmann::json narrow = j;
  const Range g = *f.members[1].design.certificate.goal_set;
  narrow["members"][1]["goal_set"] = {g[0] + 0.3 * (g[1] - g[0]), g[1] - 0.3 * (g[1] - g[0])};
  const FamilyCheck c2 = verify_family(f.config, narrow, "family.json");
  EXPECT_FALSE(c2.confirmed());
  EXPECT_NE(c2.problems[0].find("not proved invariant"), std::string::npos) << c2.problems[0];

  // The robot's row moved off the certified table by more than the widening.
  nlohmann::json moved = j;
  moved["grid"]["p"][2][5] = moved["grid"]["p"][2][5].get<double>() + 1e-6;
  const FamilyCheck c3 = verify_family(f.config, moved, "family.json");
  ASSERT_EQ(c3.problems.size(), 1u);
  EXPECT_NE(c3.problems[0].find(f.members[2].design.name), std::string::npos);

  // Designed for another box; not a family.
  nlohmann::json other = j;
  other["certificate"]["designed_under"]["push_off"] = f.config.disturbance.push_off * 0.5;
  EXPECT_THROW(verify_family(f.config, other, "family.json"), InputError);
  EXPECT_THROW(verify_family(f.config, nlohmann::json{{"omega", {0, 1}}}, "t.json"), InputError);

  // A value nested without limit is named by its type, never dumped (no stack overflow).
  nlohmann::json deep = nlohmann::json::array();
  for (int k = 0; k < 100000; ++k) {
    nlohmann::json outer = nlohmann::json::array();
    outer.push_back(std::move(deep));
    deep = std::move(outer);
  }
  nlohmann::json nested = j;
  nested["members"][0]["goal_set"] = std::move(deep);  // a copy would recurse 100,000 deep
  try {
    verify_family(f.config, nested, "family.json");
    ADD_FAILURE() << "a nested goal set was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("members[0]: 'goal_set' must be [lo, hi]"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("got an array"), std::string::npos) << e.what();
  }
}

TEST(Family, SwitchPlansTakeTheShortestRoute) {
  const SwitchingMatrix m = {{0, 1, 5, std::nullopt}, {1, 0, 1, std::nullopt}, {2, 2, 0, 1}, {3, 3, 3, 0}};
  const std::vector<SwitchPlan> plans = switch_plans(m);
  // 0 -> 2 via 1 (2 < 5); 0 -> 3 via 1, 2 (3, direct never); 1 -> 3 via 2 (2).
  ASSERT_EQ(plans.size(), 3u);
  EXPECT_EQ(plans[0].route, (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(plans[0].steps, 2);
  EXPECT_EQ(plans[0].direct, 5);
  EXPECT_EQ(plans[1].route, (std::vector<int>{0, 1, 2, 3}));
  EXPECT_EQ(plans[1].steps, 3);
  EXPECT_FALSE(plans[1].direct);
  EXPECT_EQ(plans[2].route, (std::vector<int>{1, 2, 3}));
}

TEST(Family, CHeaderReproducesTheSampledTablesAndTheMatrix) {
  const Family& f = small_family();
  const auto dir = temp_dir("header");
  write_text((dir / "family.h").string(), family_to_c_header(f, "fam"));
  std::ofstream((dir / "main.c").string()) << R"(#include <stdio.h>
#include "family.h"
int main(void) {
  int m, i, j;
  for (m = 0; m < FAM_MEMBERS; ++m)
    for (i = 0; i <= 300; ++i) {
      double w = -0.2 + 3.0 * i / 300.0, p, phi;
      if (fam_control(m, w, &p, &phi) != 0) return 1;
      printf("%d %.17g %.17g %.17g\n", m, w, p, phi);
    }
  if (fam_control(FAM_MEMBERS, 1.0, 0, 0) != -1) return 2;
  for (i = 0; i < FAM_MEMBERS; ++i)
    for (j = 0; j < FAM_MEMBERS; ++j) printf("S %d %d %d\n", i, j, fam_switch_steps[i][j]);
  return 0;
}
)";
  std::string compile;
  const std::string exe = testing::compile_c99(dir, compile);
  ASSERT_FALSE(exe.empty()) << compile;
  FILE* pipe = popen(exe.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  int controls = 0, entries = 0;
  char kind[8];
  while (std::fscanf(pipe, "%7s", kind) == 1) {
    if (kind[0] == 'S') {
      int i, j, s;
      ASSERT_EQ(std::fscanf(pipe, "%d %d %d", &i, &j, &s), 3);
      EXPECT_EQ(s, f.steps[i][j].value_or(-1));
      ++entries;
      continue;
    }
    const int m = std::atoi(kind);
    double w, p, phi;
    ASSERT_EQ(std::fscanf(pipe, "%lf %lf %lf", &w, &p, &phi), 3);
    const Control<double> u = f.members[static_cast<std::size_t>(m)].sampled.at(w);
    EXPECT_EQ(p, u.push_off) << "member " << m << " at " << w;
    EXPECT_EQ(phi, u.step_angle) << "member " << m << " at " << w;
    ++controls;
  }
  const int status = pclose(pipe);
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_EQ(controls, 4 * 301);
  EXPECT_EQ(entries, 16);
}

TEST(Family, CsvAndMatHoldEveryMemberOnTheCommonGrid) {
  const Family& f = small_family();
  std::istringstream csv(family_to_csv(f));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line.rfind("omega,p_0,p_1,p_2,p_3,phi_0,", 0), 0u) << line;
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, static_cast<int>(f.speeds.size()));

  const auto dir = temp_dir("mat");
  const std::string mat = (dir / "family.mat").string();
  write_mat(mat, family_to_mat(f));
  const MatTables back = read_mat(mat);
  ASSERT_EQ(back.targets.size(), 4u);
  for (std::size_t j = 0; j < 4; ++j) {
    EXPECT_EQ(back.targets[j], f.members[j].design.target);
    EXPECT_EQ(back.push_off[j], f.members[j].sampled.push_off());
    EXPECT_EQ(back.step_angle[j], f.members[j].sampled.step_angle());
  }
  EXPECT_EQ(back.speeds, f.speeds);
}

struct CommandResult {
  int code;
  std::string output;
};

CommandResult run(const std::string& args) {
  FILE* pipe = popen((std::string(IPWALK_CLI) + " " + args + " 2>&1").c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), pipe)) out += buf.data();
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

TEST(Family, CommandLineDesignsExportsAndReproves) {
  const std::string dir = temp_dir("cli").string();
  const std::string config = source_path("grids/ranger-code.yaml");
  const CommandResult made = run("family " + config + " --targets 0.8:1.6:3 --out " + dir + " --format mat");
  ASSERT_EQ(made.code, 0) << made.output;
  EXPECT_NE(made.output.find("COMPLETE"), std::string::npos) << made.output;
  for (const char* file : {"family.json", "family.csv", "family-switching.csv", "family.h", "family.mat"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + file)) << file;
  }
  const CommandResult proved = run("verify " + config + " " + dir + "/family.json");
  EXPECT_EQ(proved.code, 0) << proved.output;
  EXPECT_NE(proved.output.find("CONFIRMED: every member"), std::string::npos) << proved.output;

  const CommandResult bad = run("family " + config + " --targets 0.8:1.6:0 --out " + dir);
  EXPECT_EQ(bad.code, 2) << bad.output;
  EXPECT_NE(bad.output.find("'0.8:1.6:0'"), std::string::npos) << bad.output;
}

}  // namespace
}  // namespace ipwalk
