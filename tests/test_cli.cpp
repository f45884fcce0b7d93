// End-to-end checks of the ipwalk binary: exit codes and messages.
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "ipwalk/io.hpp"
#include <sys/wait.h>
#include <unistd.h>

namespace {

struct CommandResult {
  int code;
  std::string output;  // stdout and stderr
};

CommandResult run(const std::string& args) {
  const std::string command = std::string(IPWALK_CLI) + " " + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), buf.size(), pipe)) out += buf.data();
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

std::string src(const std::string& p) { return std::string(IPWALK_SOURCE_DIR) + "/" + p; }

std::string temp(const std::string& name, const std::string& text) {
  const auto dir = std::filesystem::temp_directory_path() / ("ipwalk-cli-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

TEST(Cli, VerifyRefutesTheConstantTableAndWritesJson) {
  const std::string json = temp("verify.json", "");
  const CommandResult r = run("verify " + src("grids/ranger-paper.yaml") + " " + src("grids/constant-p6-phi0.3.csv") +
                    " --target 1.2787 --cells 200 --json " + json);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("NOT CERTIFIED"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("counterexample"), std::string::npos) << r.output;
  std::ifstream in(json);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["certified"], false);
  EXPECT_FALSE(j["counterexamples"].empty());
  EXPECT_GE(j["cells"].size(), 200u);  // the goal set's edge cells are split finer
}

TEST(Cli, SimulateReportsFallsByMode) {
  const std::string json = temp("sim.json", "");
  const CommandResult r = run("simulate " + src("grids/ranger-paper.yaml") + " " + src("grids/constant-p6-phi0.3.csv") +
                    " --runs 100 --steps 200 --json " + json);
  EXPECT_EQ(r.code, 1) << r.output;  // falls were seen: the answer is "no"
  std::ifstream in(json);
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const char* key : {"runs", "steps", "falls", "falls_by_mode", "final_speed", "seconds", "steps_per_second"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["runs"], 100);
  EXPECT_GT(j["falls_by_mode"]["heel_strike"].get<int>(), 0);
}

TEST(Cli, ReadsMatlabTablesAndPicksTheNearestTarget) {
  ipwalk::MatTables t;
  t.speeds = {0.0, 1.0, 2.5573423705088847};
  t.targets = {0.64, 1.28};
  t.push_off = {{6.0, 6.0, 6.0}, {12.5, 12.5, 12.5}};  // the second column breaks the push-off limit
  t.step_angle = {{0.3, 0.3, 0.3}, {0.3, 0.3, 0.3}};
  const std::string mat = temp("tables.mat", "");
  ipwalk::write_mat(mat, t);
  CommandResult r = run("simulate " + src("grids/ranger-paper.yaml") + " " + mat + " --target 0.6 --runs 10 --steps 10");
  EXPECT_LE(r.code, 1) << r.output;  // runs (0: no fall seen, 1: a fall)
  EXPECT_NE(r.output.find("10 runs"), std::string::npos) << r.output;
  // --target near the second column selects it, and its bad value is named.
  r = run("simulate " + src("grids/ranger-paper.yaml") + " " + mat + " --target 1.3 --runs 10 --steps 10");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("push_off_max"), std::string::npos) << r.output;
  r = run("verify " + src("grids/ranger-paper.yaml") + " " + mat + " --target 0.64 --cells 50");
  EXPECT_EQ(r.code, 1) << r.output;  // runs, and the constant column is not certified
  EXPECT_NE(r.output.find("NOT CERTIFIED"), std::string::npos) << r.output;
}

TEST(Cli, WarnsWhenATableWasDesignedUnderAnotherConfig) {
  // A review found the warning given for .json tables but not for .mat ones.
  ipwalk::MatTables t;
  t.speeds = {0.0, 2.5573423705088847};
  t.targets = {1.28};
  t.push_off = {{6.0, 6.0}};
  t.step_angle = {{0.3, 0.3}};
  t.config = ipwalk::to_json(ipwalk::load_config(src("grids/ranger-paper.yaml")));
  const std::string mat = temp("carries-config.mat", "");
  ipwalk::write_mat(mat, t);
  const std::string json = temp("carries-config.json", nlohmann::json({{"omega", t.speeds}, {"p", t.push_off[0]},
                                                                       {"phi", t.step_angle[0]}, {"config", t.config}})
                                                           .dump());
  const std::string warning = "was designed under another config than";
  for (const std::string& table : {mat, json}) {
    CommandResult r = run("simulate " + src("grids/ranger-paper.yaml") + " " + table + " --runs 5 --steps 5");
    EXPECT_LE(r.code, 1) << r.output;
    EXPECT_EQ(r.output.find(warning), std::string::npos) << table << ": " << r.output;
    r = run("simulate " + src("grids/ranger-code.yaml") + " " + table + " --runs 5 --steps 5");
    EXPECT_LE(r.code, 1) << r.output;
    EXPECT_NE(r.output.find(warning), std::string::npos) << table << ": " << r.output;
  }
}

TEST(Cli, VerifyTakesTheTargetADesignJsonCarries) {
  const std::string with = temp("with-target.json", R"({"omega": [0, 2.5573423705088847], "p": [6, 6], "phi": [0.3, 0.3], "target": 1.2})");
  CommandResult r = run("verify " + src("grids/ranger-paper.yaml") + " " + with + " --cells 50");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("target 1.200 rad/s"), std::string::npos) << r.output;
  const std::string without = temp("no-target.json", R"({"omega": [0, 2.5573423705088847], "p": [6, 6], "phi": [0.3, 0.3]})");
  r = run("verify " + src("grids/ranger-paper.yaml") + " " + without + " --cells 50");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--target is required"), std::string::npos) << r.output;
  // A JSON that is no table (a design's report.json) says why, not that a target is missing.
  const std::string report = temp("report.json", R"({"controllers": [], "format": "ipwalk-design-report"})");
  r = run("verify " + src("grids/ranger-paper.yaml") + " " + report);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown key 'controllers'"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("--target is required"), std::string::npos) << r.output;
}

TEST(Cli, DesignWritesCertifiedTablesTheFrontAndTheBound) {
  const auto dir = std::filesystem::temp_directory_path() / ("ipwalk-cli-design-" + std::to_string(::getpid()));
  const CommandResult r = run("design " + src("grids/ranger-code.yaml") + " --target 1.2786711852544423 --out " +
                              dir.string());
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("| ranger-code-w1.279 | 1.279 | yes |"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("front (design engine"), std::string::npos) << r.output;
  std::ifstream in(dir / "report.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  const nlohmann::json& c = j["controllers"][0];
  EXPECT_EQ(c["certified"], true);
  EXPECT_LE(c["max_steps_to_goal"].get<int>(), 3);
  for (const char* key : {"front", "width_lower_bound", "width_ratio", "goal_set", "width"}) EXPECT_TRUE(c.contains(key)) << key;
  EXPECT_GT(c["width_ratio"].get<double>(), 1.0);
  for (const nlohmann::json& p : c["front"])
    for (const char* key : {"max_steps", "goal_set", "width"}) EXPECT_TRUE(p.contains(key)) << key;
  // The exported file verifies on its own.
  const CommandResult again = run("verify " + src("grids/ranger-code.yaml") + " " + (dir / "ranger-code-w1.279.json").string());
  EXPECT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("CERTIFIED"), std::string::npos) << again.output;

  // It describes itself, and the command it records makes the same table bit for bit.
  std::ifstream exported(dir / "ranger-code-w1.279.json");
  const nlohmann::json e = nlohmann::json::parse(exported);
  for (const char* key : {"format", "format_version", "ipwalk_version", "units", "config", "settings", "reproduce"})
    EXPECT_TRUE(e.contains(key)) << key;
  EXPECT_EQ(e["config"]["disturbance"]["speed"], 0.04);
  const auto second = dir / "again";
  const std::string command = e["reproduce"].get<std::string>();
  ASSERT_EQ(command.rfind("ipwalk design ", 0), 0u) << command;
  const CommandResult remade = run(command.substr(7) + " --out " + second.string());
  ASSERT_EQ(remade.code, 0) << remade.output;
  std::ifstream in2(second / "ranger-code-w1.279.json");
  const nlohmann::json e2 = nlohmann::json::parse(in2);
  for (const char* key : {"omega", "p", "phi"}) EXPECT_EQ(e2[key], e[key]) << key;
  // The header carries the certificate's numbers.
  std::ifstream header(dir / "ranger-code-w1.279.h");
  const std::string h((std::istreambuf_iterator<char>(header)), std::istreambuf_iterator<char>());
  for (const char* define : {"_GOAL_SET_LO ", "_D_SPEED 0.040000000000000001", "_IPWALK_VERSION \"", "_MAX_STEPS_TO_GOAL "})
    EXPECT_NE(h.find(define), std::string::npos) << define;
  std::filesystem::remove_all(dir);
}

TEST(Cli, FamilyFileDescribesItselfLikeEveryExport) {
  // A review found family.json without config_file and settings.
  const auto dir = std::filesystem::temp_directory_path() / ("ipwalk-cli-family-" + std::to_string(::getpid()));
  const CommandResult r = run("family " + src("grids/ranger-code.yaml") + " --targets 0.6:1.2:2 --max-steps 4 --out " +
                              dir.string());
  ASSERT_EQ(r.code, 0) << r.output;
  std::ifstream in(dir / "family.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  for (const char* key : {"format", "format_version", "ipwalk_version", "units", "config", "config_file", "settings"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["config_file"], src("grids/ranger-code.yaml"));
  EXPECT_EQ(j["settings"]["targets"], "0.6:1.2:2");
  EXPECT_EQ(j["settings"]["design"]["max_steps"], "4");
  // The extra keys do not stop the file from being re-proved.
  const CommandResult again = run("verify " + src("grids/ranger-code.yaml") + " " + (dir / "family.json").string());
  EXPECT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("CONFIRMED"), std::string::npos) << again.output;
  std::filesystem::remove_all(dir);
}

TEST(Cli, TrapsAreClosed) {
  const std::string config = src("grids/ranger-paper.yaml");
  // Two targets that round alike get files of their own.
  const auto dir = std::filesystem::temp_directory_path() / ("ipwalk-cli-traps-" + std::to_string(::getpid()));
  CommandResult r = run("design " + config + " --target 1.2786 1.2789 --out " + dir.string());
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir / "ranger-paper-w1.2786.json"));
  EXPECT_TRUE(std::filesystem::exists(dir / "ranger-paper-w1.2789.json"));
  r = run("design " + config + " --target 1.2 1.2 --out " + dir.string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("twice"), std::string::npos) << r.output;

  // A .mat of several tables needs --target, and says which there are; one of one column carries its target.
  ipwalk::MatTables t;
  t.speeds = {0.0, 2.5573423705088847};
  t.targets = {0.64, 1.28};
  t.push_off = {{6.0, 6.0}, {6.0, 6.0}};
  t.step_angle = {{0.3, 0.3}, {0.3, 0.3}};
  const std::string two = temp("two.mat", "");
  ipwalk::write_mat(two, t);
  r = run("verify " + config + " " + two + " --cells 50");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("wTarget = 0.64, 1.28"), std::string::npos) << r.output;
  t.targets = {1.1};
  t.push_off.pop_back();
  t.step_angle.pop_back();
  const std::string one = temp("one.mat", "");
  ipwalk::write_mat(one, t);
  r = run("verify " + config + " " + one + " --cells 50");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("target 1.100 rad/s"), std::string::npos) << r.output;

  // paper-check takes the target a design .json carries; a table designed elsewhere is named.
  r = run("paper-check " + src("grids/ranger-code.yaml") + " " + (dir / "ranger-paper-w1.2786.json").string());
  EXPECT_LE(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("warning: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("another config"), std::string::npos) << r.output;
  const std::string partial = temp("partial.csv", "omega,p,phi\n0.5,6,0.3\n2,6,0.3\n");
  r = run("verify " + config + " " + partial + " --target 1.2 --cells 50");
  EXPECT_NE(r.output.find("covers measured speeds [0.500, 2.000]"), std::string::npos) << r.output;
  std::filesystem::remove_all(dir);
}

TEST(Cli, DesignMaxStepsTakesACountOrNone) {
  const auto dir = std::filesystem::temp_directory_path() / ("ipwalk-cli-none-" + std::to_string(::getpid()));
  CommandResult r = run("design " + src("grids/ranger-code.yaml") + " --target 1.2786711852544423 --max-steps none --out " +
                        dir.string());
  EXPECT_EQ(r.code, 0) << r.output;
  r = run("design " + src("grids/ranger-code.yaml") + " --max-steps three --out " + dir.string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--max-steps"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("three"), std::string::npos) << r.output;
  std::filesystem::remove_all(dir);
}

// --steps-bound: beside each certified design, the proved bound of goal sets
// entered within its certified worst-case steps, which that design (a
// counterexample to anything higher) can never beat.
TEST(Cli, DesignStepsBoundIsNeverAboveTheDesign) {
  const auto dir = std::filesystem::temp_directory_path() / ("ipwalk-cli-steps-" + std::to_string(::getpid()));
  const CommandResult r = run("design " + src("grids/ranger-code.yaml") +
                              " --target 1.2786711852544423 --steps-bound --out " + dir.string());
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("within 3 worst-case steps (proved"), std::string::npos) << r.output;
  std::ifstream in(dir / "report.json");
  const nlohmann::json c = nlohmann::json::parse(in)["controllers"][0];
  ASSERT_TRUE(c["steps_width_lower_bound"].is_object()) << c.dump();
  EXPECT_EQ(c["steps_width_lower_bound"]["steps"], c["max_steps_to_goal"]);
  EXPECT_LE(c["steps_width_lower_bound"]["bound"].get<double>(), c["width"].get<double>());
  EXPECT_GE(c["steps_width_lower_bound"]["bound"].get<double>(), c["width_lower_bound"].get<double>());
  EXPECT_GE(c["steps_width_ratio"].get<double>(), 1.0);
  std::filesystem::remove_all(dir);
}

TEST(Cli, LimitsBracketsTheGoalWidthAndWritesJson) {
  const std::string json = temp("limits.json", "");
  const CommandResult r = run("limits " + src("grids/ranger-code.yaml") + " --target 1.9180067778816634 --json " + json);
  EXPECT_EQ(r.code, 0) << r.output;
  std::ifstream in(json);
  const nlohmann::json j = nlohmann::json::parse(in);
  const nlohmann::json& t = j["targets"][0];
  EXPECT_LE(t["width_lower_bound"].get<double>(), t["width_upper_bound"].get<double>());
  EXPECT_LE(t["radius_lower_bound"].get<double>(), t["radius_upper_bound"].get<double>());
  EXPECT_LE(t["width_upper_bound"].get<double>() / t["width_lower_bound"].get<double>(), 1.10);
  EXPECT_EQ(t["goal_set_upper_bound"].size(), 2u);
  EXPECT_TRUE(t["steps_width_lower_bound"].is_null());  // only with --steps
}

// --steps K adds the proved width bound of goal sets entered within K steps:
// never below the invariant bound, never above what ipwalk certifies within
// K steps (the narrowest controller needs more than 3 here, so only the
// first holds for it); K out of range is a usage error.
TEST(Cli, LimitsStepsAddsTheKStepBound) {
  const std::string json = temp("limits-steps.json", "");
  const std::string config = src("grids/ranger-code.yaml");
  const CommandResult r = run("limits " + config + " --target 1.2786711852544423 --steps 3 --json " + json);
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("within 3 worst-case steps: proved width >="), std::string::npos) << r.output;
  std::ifstream in(json);
  const nlohmann::json t = nlohmann::json::parse(in)["targets"][0];
  const nlohmann::json& b = t["steps_width_lower_bound"];
  ASSERT_TRUE(b.is_object()) << t.dump();
  EXPECT_EQ(b["steps"].get<int>(), 3);
  EXPECT_GE(b["bound"].get<double>(), t["width_lower_bound"].get<double>());
  EXPECT_LE(b["bound"].get<double>(), t["width_upper_bound"].get<double>());
  for (const char* steps : {"0", "21", "x"}) {
    const CommandResult bad = run("limits " + config + " --steps " + steps);
    EXPECT_EQ(bad.code, 2) << steps << ": " << bad.output;
    EXPECT_NE(bad.output.find("--steps"), std::string::npos) << bad.output;
  }
}

TEST(Cli, BadInputGivesAClearErrorAndExitCode2) {
  std::ifstream in(src("grids/ranger-paper.yaml"));
  std::string yaml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string bad_mass = temp("bad-mass.yaml", std::string(yaml).replace(yaml.find("mass: 9.91"), 10, "mass: -9.91"));
  CommandResult r = run("simulate " + bad_mass + " " + src("grids/constant-p6-phi0.3.csv"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("bad-mass.yaml"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("walker.mass"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("-9.91"), std::string::npos) << r.output;

  const std::string broken = temp("broken.yaml", "walker: {mass: 1\n");
  r = run("simulate " + broken + " " + src("grids/constant-p6-phi0.3.csv"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("malformed YAML"), std::string::npos) << r.output;

  const std::string decreasing = temp("decreasing.csv", "omega,p,phi\n0,1,0.2\n1,1,0.2\n0.5,1,0.2\n");
  r = run("verify " + src("grids/ranger-paper.yaml") + " " + decreasing + " --target 1.0");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("decreasing.csv"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("row 3"), std::string::npos) << r.output;

  const std::string nan_table = temp("nan.csv", "omega,p,phi\n0,nan,0.2\n1,1,0.2\n");
  r = run("verify " + src("grids/ranger-paper.yaml") + " " + nan_table + " --target 1.0");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("not finite"), std::string::npos) << r.output;

  const std::string too_big = temp("big.csv", "omega,p,phi\n0,20,0.2\n1,1,0.2\n");
  r = run("simulate " + src("grids/ranger-paper.yaml") + " " + too_big);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("push_off_max"), std::string::npos) << r.output;

  r = run("verify " + src("grids/ranger-paper.yaml") + " " + src("grids/constant-p6-phi0.3.csv") + " --target 7");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--target"), std::string::npos) << r.output;

  // A table whose node spacing overflows double precision (no robot could
  // interpolate it) is refused, not verified.
  const std::string overflow = temp("overflow.csv", "omega,p,phi\n-1e308,7.096113609688055,0.37476582363448235\n1e308,0,0\n");
  r = run("verify " + src("grids/ranger-paper.yaml") + " " + overflow + " --target 1.2786711852544423");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("overflows"), std::string::npos) << r.output;

  r = run("simulate /nonexistent.yaml " + src("grids/constant-p6-phi0.3.csv"));
  EXPECT_EQ(r.code, 2) << r.output;
  r = run("frobnicate");
  EXPECT_EQ(r.code, 2) << r.output;
}

TEST(Cli, EveryUsageErrorExitsTwoWithTheReason) {
  const std::string config = src("grids/ranger-paper.yaml"), table = src("grids/constant-p6-phi0.3.csv");
  const std::string cases[][2] = {
      {"verify " + config + " " + table + " --bogus", "--bogus"},
      {"verify " + config + " /nonexistent.csv", "/nonexistent.csv"},
      {"simulate " + config + " " + table + " --runs -3", "--runs"},
      {"design " + config + " --threads -1", "--threads"},
      {"design", "config"},
      {"", "subcommand"},
  };
  // Every command: an unknown flag, a missing file, an out-of-range value.
  const std::string commands[][2] = {{"verify", " " + table + " --cells 0"},     {"simulate", " " + table + " --steps -1"},
                                     {"design", " --max-nodes 2"},               {"limits", " --threads -1"},
                                     {"family", " --targets 0.3:2.2:1"},          {"nlp", " --points 1"},
                                     {"paper-check", " " + table + " --target -1"}, {"compare", " --runs -1"},
                                     {"markov", " " + table + " --bins 0"},       {"robustness", " " + table + " --bins 0"}};
  for (const auto& [command, out_of_range] : commands) {
    for (const std::string& args : {command + " " + config + " --bogus", command + " /nonexistent.yaml",
                                    command + " " + config + out_of_range}) {
      const CommandResult r = run(args + (command == "family" && args.find("--targets") == std::string::npos
                                              ? " --targets 0.3:2.2:4" : ""));
      EXPECT_EQ(r.code, 2) << args << "\n" << r.output;
      EXPECT_NE(r.output.find("error"), std::string::npos) << args << "\n" << r.output;
    }
  }
  for (const auto& [args, named] : cases) {
    const CommandResult r = run(args);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.output;
    EXPECT_NE(r.output.find("ipwalk: error:"), std::string::npos) << args << "\n" << r.output;
    EXPECT_NE(r.output.find(named), std::string::npos) << args << "\n" << r.output;
  }
  const CommandResult version = run("--version");
  EXPECT_EQ(version.code, 0);
  EXPECT_NE(version.output.find("ipwalk 0."), std::string::npos) << version.output;
  const CommandResult help = run("simulate --help");
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.output.find("1000"), std::string::npos) << help.output;  // defaults are shown
}

// Issue 7, items 5 and 12: thread counts are capped with a clear message (not
// std::terminate when a thread cannot be created), seeds do not wrap, and a
// bad command line exits 2 like any bad input.
TEST(Cli, ThreadCountsAndSeedsAreBounded) {
  const std::string config = src("grids/ranger-paper.yaml"), table = src("grids/constant-p6-phi0.3.csv");
  for (const std::string& cmd : {"simulate " + config + " " + table + " --runs 10 --steps 10 --threads 10000",
                                 "verify " + config + " " + table + " --target 1.2 --cells 20 --threads 10000",
                                 "limits " + config + " --threads 10000", "nlp " + config + " --processes 10000"}) {
    const CommandResult r = run(cmd);
    EXPECT_EQ(r.code, 2) << cmd << "\n" << r.output;
    EXPECT_NE(r.output.find("10000"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("256"), std::string::npos) << r.output;
  }
  CommandResult r = run("simulate " + config + " " + table + " --runs 10 --steps 10 --threads 256");
  EXPECT_EQ(r.code, 0) << r.output;
  r = run("simulate " + config + " " + table + " --runs 10 --steps 10 --seed -1");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--seed"), std::string::npos) << r.output;
  EXPECT_EQ(run("frobnicate").code, 2);
  EXPECT_EQ(run("verify " + config).code, 2);  // a missing argument
  EXPECT_EQ(run("--help").code, 0);
}

// Issue 7, item 12: sizes are bounded with a clear message, and an output
// folder that cannot be one fails before the work.
TEST(Cli, SizesAreBoundedAndOutputsCheckedFirst) {
  const std::string config = src("grids/ranger-paper.yaml"), table = src("grids/constant-p6-phi0.3.csv");
  CommandResult r = run("verify " + config + " " + table + " --target 1.2 --cells 1000000000");
  EXPECT_EQ(r.code, 2) << r.output;
  // Named with its value and its range (the help shows the same range).
  EXPECT_NE(r.output.find("--cells: Value 1000000000 not in range 1 to 100000"), std::string::npos) << r.output;
  r = run("simulate " + config + " " + table + " --runs 1000000000 --steps 1");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--runs 1000000000"), std::string::npos) << r.output;
  r = run("verify " + config + " " + table + " --target 1.2 --json /nonexistent-folder/report.json");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("/nonexistent-folder"), std::string::npos) << r.output;
  EXPECT_EQ(r.output.find("verify " + table), std::string::npos) << "worked before failing:\n" << r.output;
  const std::string file = temp("not-a-folder", "x");
  for (const std::string& cmd : {"design " + config + " --target 1.2786711852544423 --out " + file,
                                 "nlp " + config + " --points 3 --out " + file}) {
    r = run(cmd);
    EXPECT_EQ(r.code, 2) << r.output;
    EXPECT_NE(r.output.find("not-a-folder"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("not a folder"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("| controller"), std::string::npos) << "worked before failing:\n" << r.output;
  }
}

}  // namespace

// Progress on stderr on a terminal (a pseudo-terminal from util-linux's
// `script`), nothing extra when stderr is redirected; the answer on stdout
// is the same either way.
TEST(Cli, ProgressOnATerminalOnly) {
  const std::string args = "verify " + src("grids/ranger-paper.yaml") + " " + src("grids/constant-p6-phi0.3.csv") +
                           " --target 1.2787 --cells 200";
  const std::string answer = temp("answer.txt", ""), tty = temp("tty.txt", ""), plain = temp("plain.txt", "");
  const std::string inner = std::string(IPWALK_CLI) + " " + args + " >" + answer;
  ASSERT_EQ(std::system(("script -qec '" + inner + "' /dev/null >" + tty + " 2>&1").c_str()) >> 8, 1);
  std::ifstream tty_in(tty);
  const std::string shown((std::istreambuf_iterator<char>(tty_in)), std::istreambuf_iterator<char>());
  EXPECT_NE(shown.find("verify: enclosing cells"), std::string::npos) << shown;
  EXPECT_NE(shown.find("100 %"), std::string::npos) << shown;
  EXPECT_NE(shown.find("\r\033[K"), std::string::npos) << "the line is cleared";
  const CommandResult redirected = run(args + " 2>" + plain);
  EXPECT_EQ(redirected.code, 1);
  std::ifstream plain_in(plain), answer_in(answer);
  const std::string quiet((std::istreambuf_iterator<char>(plain_in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(quiet, "");
  const std::string on_tty((std::istreambuf_iterator<char>(answer_in)), std::istreambuf_iterator<char>());
  const auto without_time = [](std::string s) { return s.substr(0, s.find("NOT CERTIFIED")); };
  EXPECT_EQ(without_time(on_tty), without_time(redirected.output));
}

// Every long command stops at its time limit with "unknown", never an answer.
TEST(Cli, TimeLimitsStopWithUnknown) {
  const std::string config = src("grids/ranger-paper.yaml"), table = src("grids/constant-p6-phi0.3.csv");
  const CommandResult v = run("verify " + config + " " + table + " --target 1.2787 --time-limit 1e-9");
  EXPECT_EQ(v.code, 1) << v.output;
  EXPECT_NE(v.output.find("TIME LIMIT"), std::string::npos) << v.output;
  const CommandResult m = run("markov " + config + " " + table + " --bins 200 --time-limit 1e-9");
  EXPECT_EQ(m.code, 1) << m.output;
  EXPECT_NE(m.output.find("TIME LIMIT"), std::string::npos) << m.output;
  EXPECT_NE(m.output.find("expected steps to a fall   : [0, inf]"), std::string::npos) << m.output;
  const std::string out = (std::filesystem::temp_directory_path() / ("ipwalk-cli-nlp-" + std::to_string(::getpid()))).string();
  const CommandResult n = run("nlp " + config + " --points 20 --time-limit 1e-9 --out " + out);
  EXPECT_EQ(n.code, 1) << n.output;
  EXPECT_NE(n.output.find("time limit"), std::string::npos) << n.output;
  const CommandResult sim = run("simulate " + config + " " + table + " --runs 100000 --steps 1000 --time-limit 1e-9");
  EXPECT_EQ(sim.code, 1) << sim.output;
  EXPECT_NE(sim.output.find("TIME LIMIT reached: 0 of 100000 runs done"), std::string::npos) << sim.output;
  const std::string dir = (std::filesystem::temp_directory_path() / ("ipwalk-cli-tl-" + std::to_string(::getpid()))).string();
  const CommandResult d = run("design " + config + " --target 1.2786711852544423 --time-limit 1e-9 --out " + dir);
  EXPECT_EQ(d.code, 1) << d.output;
  EXPECT_NE(d.output.find("TIME LIMIT reached: ranger-paper-w1.279 is not certified"), std::string::npos) << d.output;
  const CommandResult l = run("limits " + config + " --target 1.2786711852544423 --time-limit 1e-9");
  EXPECT_EQ(l.code, 1) << l.output;
  for (const char* command : {"verify", "simulate", "markov", "nlp", "compare", "robustness", "design", "limits"}) {
    const std::string c = command;
    const std::string rest = c == "nlp" || c == "compare" || c == "design" || c == "limits" ? "" : " " + table;
    const CommandResult bad = run(std::string(command) + " " + config + rest + " --time-limit -1");
    EXPECT_EQ(bad.code, 2) << command << ": " << bad.output;
  }
}
