#include "ipwalk/io.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <cstdint>
#include <tuple>
#include <cstring>
#include <limits>
#include <sstream>

#include <unistd.h>

#include <gtest/gtest.h>

#include "fixtures.hpp"

namespace ipwalk {
namespace {

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string paper_text() { return read(testing::source_path("grids/ranger-paper.yaml")); }

/// The message of the InputError that parsing `text` raises ("" if none).
std::string config_error(const std::string& text) {
  return testing::input_error_of([&] { parse_config(text, "test.yaml"); });
}

std::string replace(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

/// Expects an error message (non-empty) holding every word.
void expect_words(const std::string& error, const std::string& input, std::initializer_list<std::string> words) {
  ASSERT_FALSE(error.empty()) << "accepted " << input;
  for (const std::string& w : words) EXPECT_NE(error.find(w), std::string::npos) << "'" << w << "' not in: " << error;
}

TEST(Config, ShippedFilesMatchTableI) {
  const Config paper = testing::paper_config();
  EXPECT_EQ(paper.name, "ranger-paper");
  EXPECT_DOUBLE_EQ(paper.walker.mass, 9.91);
  EXPECT_NEAR(paper.limits.push_off_max, 0.4 * 9.91 * std::sqrt(9.81 * 0.96), 1e-12);
  EXPECT_NEAR(paper.limits.speed_max, 0.8 * std::sqrt(9.81 / 0.96), 1e-12);
  EXPECT_NEAR(paper.disturbance.speed, 0.05 * paper.limits.speed_max, 1e-12);
  EXPECT_NEAR(paper.disturbance.push_off, 0.05 * paper.limits.push_off_max, 1e-12);
  EXPECT_NEAR(paper.disturbance.step_angle, 0.05 * paper.limits.step_angle_max, 1e-12);
  EXPECT_NEAR(paper.disturbance.leg_length, 0.05 * paper.walker.leg_length, 1e-12);
  ASSERT_EQ(paper.targets.size(), 3u);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(paper.targets[k], 0.2 * (k + 1) * std::sqrt(9.81 / 0.96), 1e-12);
  EXPECT_EQ(paper.table_points, 50);

  const Config code = load_config(testing::source_path("grids/ranger-code.yaml"));
  EXPECT_DOUBLE_EQ(code.disturbance.speed, 0.04);
  EXPECT_EQ(code.disturbance.push_off, paper.disturbance.push_off);
  EXPECT_EQ(code.targets, paper.targets);
}

TEST(Config, ErrorsNameFileKeyAndValue) {
  const std::string text = paper_text();
  const auto expect_error = [&](const std::string& from, const std::string& to, std::initializer_list<std::string> words) {
    expect_words(config_error(replace(text, from, to)), to, words);
  };
  expect_error("mass: 9.91", "mass: -1", {"test.yaml", "walker.mass", "-1", "positive"});
  expect_error("mass: 9.91", "mass: 0", {"walker.mass", "0"});
  expect_error("mass: 9.91", "mass: .nan", {"walker.mass", "nan"});
  expect_error("mass: 9.91", "mass: heavy", {"walker.mass", "heavy"});
  expect_error("leg_length: 0.96 ", "leg_length: .inf ", {"walker.leg_length", "inf"});
  expect_error("step_angle_max: 0.5235987755982988", "step_angle_max: 0.8", {"limits.step_angle_max", "0.8", "45"});
  expect_error("push_off: 0.6082383094018332", "push_off: -0.1", {"disturbance.push_off", "-0.1"});
  expect_error("targets: [0.6393355926272212,", "targets: [3.0,", {"targets[0]", "3"});
  expect_error("  speed_max: 2.5573423705088847       # rad/s = 0.8 sqrt(g/l)\n", "\n", {"missing key", "limits.speed_max"});
  expect_error("table_points: 50", "table_points: 2.5", {"table_points", "whole number"});
  expect_error("table_points: 50", "table_pionts: 50", {"unknown key", "table_pionts", "did you mean 'table_points'"});
  // An optional key misspelt gets the key it looks like too.
  expect_error("  max_nodes: 100", "  max_node: 100", {"unknown key 'engine.max_node'", "did you mean 'engine.max_nodes'"});
  // A required key misspelt: the message names the missing key and the typo.
  expect_error("mass: 9.91", "mas: 9.91", {"missing key", "walker.mass", "unknown key", "walker.mas'", "typo"});
  expect_error("  measured_pieces: 8", "  measured_pieces: 0", {"engine.measured_pieces", "0"});
  expect_error("  step_angle_steps: 128", "  step_angle_steps: 3", {"engine.step_angle_steps", "3"});
  EXPECT_NE(config_error("walker: [1, 2\n").find("malformed YAML"), std::string::npos);
  EXPECT_NE(config_error("").find("empty"), std::string::npos);
  EXPECT_THROW(load_config("/nonexistent/ranger.yaml"), InputError);
}

// Issue 7, item 8: duplicates, quoted numbers, non-string keys, unsafe names.
TEST(Config, YamlIsReadStrictly) {
  const std::string text = paper_text();
  const auto expect_error = [&](const std::string& yaml, std::initializer_list<std::string> words) {
    expect_words(config_error(yaml), yaml.substr(0, 300), words);
  };
  expect_error(replace(text, "mass: 9.91", "mass: 9.91\n  mass: -5"), {"test.yaml", "duplicate key 'walker.mass'"});
  expect_error(text + "walker:\n  mass: 1\n  gravity: 1\n  leg_length: 1\n", {"duplicate key 'walker'"});
  expect_error(replace(text, "mass: 9.91", "mass: \"9.91\""), {"walker.mass", "string", "9.91"});
  expect_error(replace(text, "mass: 9.91", "mass: '9.91'"), {"walker.mass", "string"});
  expect_error(replace(text, "targets: [0.6393355926272212,", "targets: [\"0.6393355926272212\","), {"targets[0]", "string"});
  expect_error(text + "[1, 2]: 3\n", {"test.yaml", "not a string"});
  expect_error(replace(text, "walker:\n", "walker:\n  ? {a: 1}\n  : 2\n"), {"test.yaml", "'walker'", "not a string"});
  for (const std::string& bad : std::vector<std::string>{"../../escaped", "\"\"", "\"a\\nb\"", "/etc/x", ".hidden", "-rf", "a b",
                                 std::string(65, 'x')}) {
    expect_error(replace(text, "name: ranger-paper", "name: " + bad), {"test.yaml", "key 'name'"});
  }
  EXPECT_EQ(parse_config(replace(text, "name: ranger-paper", "name: my_robot-2.v+1"), "t.yaml").name, "my_robot-2.v+1");
  // Without a name, the file's stem, made safe.
  EXPECT_EQ(parse_config(replace(text, "name: ranger-paper\n", ""), "dir/my config.yaml").name, "my_config");
  EXPECT_EQ(parse_config(replace(text, "name: ranger-paper\n", ""), "dir/.yaml").name, "config.yaml");
}

// Issue 7, items 9 and 12: physically meaningless values and absurd sizes
// are refused with the rule in the message.
TEST(Config, MeaninglessValuesAndSizesAreRefusedWithTheRule) {
  const std::string text = paper_text();
  const auto expect_error = [&](const std::string& from, const std::string& to, std::initializer_list<std::string> words) {
    expect_words(config_error(replace(text, from, to)), to, words);
  };
  expect_error("push_off: 0.6082383094018332", "push_off: 13", {"disturbance.push_off", "13", "limits.push_off_max"});
  expect_error("step_angle: 0.02617993877991494", "step_angle: 0.6", {"disturbance.step_angle", "0.6", "limits.step_angle_max"});
  expect_error("speed: 0.12786711852544425", "speed: 3", {"disturbance.speed", "3", "limits.speed_max"});
  expect_error("step_angle_max: 0.5235987755982988", "step_angle_max: 0.77", {"disturbance.step_angle", "0.77", "45 deg"});
  expect_error("mass: 9.91", "mass: 4.9e-324", {"walker.mass", "e-324", "1e-06"});
  expect_error("gravity: 9.81", "gravity: 1e308", {"walker.gravity", "1e+308", "1e+06"});
  expect_error("  push_off_max: 12.164766188036664", "  push_off_max: 1e300", {"limits.push_off_max", "1e+06"});
  expect_error("  cells: 1000", "  cells: 1000000000", {"verify.cells", "1000000000", "100000"});
  expect_error("table_points: 50", "table_points: 1000000000", {"table_points", "100000"});
  expect_error("  max_nodes: 100", "  max_nodes: 1000000000", {"engine.max_nodes", "100000"});
  // The edges themselves are allowed.
  EXPECT_EQ(config_error(replace(text, "speed: 0.12786711852544425", "speed: 2.5573423705088847")), "");
  EXPECT_EQ(config_error(replace(text, "  cells: 1000", "  cells: 100000")), "");
}

TEST(CHeader, CompilesAndReproducesTheLibraryInterpolation) {
  const ControllerTable t({0.0, 0.4, 1.1, 2.5}, {12.0, 6.5, 0.25, 0.0}, {0.45, 0.2, 0.31, 0.4});
  const auto dir = std::filesystem::temp_directory_path() / ("ipwalk-header-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  write_text((dir / "ctrl.h").string(), table_to_c_header(t, "ctrl", "test table"));
  // A C99 program that prints the header's interpolation at many speeds.
  std::ofstream((dir / "main.c").string()) << R"(#include <stdio.h>
#include "ctrl.h"
int main(void) {
  int i;
  for (i = 0; i <= 400; ++i) {
    double w = -0.5 + 3.5 * i / 400.0, p, phi;
    ctrl_control(w, &p, &phi);
    printf("%.17g %.17g %.17g\n", w, p, phi);
  }
  return 0;
}
)";
  std::string compile;
  const std::string exe = testing::compile_c99(dir, compile);
  ASSERT_FALSE(exe.empty()) << compile;
  FILE* pipe = popen(exe.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  double w, p, phi;
  int lines = 0;
  while (std::fscanf(pipe, "%lf %lf %lf", &w, &p, &phi) == 3) {
    const Control<double> u = t.at(w);
    EXPECT_EQ(p, u.push_off) << "at " << w;
    EXPECT_EQ(phi, u.step_angle) << "at " << w;
    ++lines;
  }
  pclose(pipe);
  EXPECT_EQ(lines, 401);
}

/// The float and double headers, compiled with warnings as errors and FMA
/// contraction on (-O2 -march=native -ffp-contract=fast) or off, evaluate
/// 10^6 random measured speeds within their stated bound of the real-valued
/// interpolant of their own nodes (the enclosure the certificate uses).
TEST(CHeader, FloatAndDoubleHeadersStayWithinTheirRoundingBound) {
  // Near-jumps and nodes near 0 beside large ones: where rounding is largest.
  const ControllerTable t64({0.0, 0.5838640025846958, 0.61, 1.7831016403259328, 1.79, 2.5573423705088847},
                            {9.214524191429074, 9.214524191429074, 3.3, 1.0443055175278781e-05, 12.1, 0.0},
                            {0.45, 0.2, 0.21, 0.31, 0.05, 0.5});
  const auto dir = std::filesystem::temp_directory_path() / ("ipwalk-float-header-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  for (const ControllerTable& t : {t64, t64.in_binary32()}) {
    const bool single = t.arithmetic() == Arithmetic::binary32;
    write_text((dir / "ctrl.h").string(), table_to_c_header(t, "ctrl", "test table"));
    const std::string type = single ? "float" : "double";
    // Random measured speeds over [-0.3, 2.9] from a 64-bit LCG, in the header's type.
    std::ofstream((dir / "main.c").string()) << "#include <stdio.h>\n#include \"ctrl.h\"\n"
        << "int main(void) {\n  unsigned long long s = 12345u;\n  long i;\n  FILE* f = fopen(\"" << (dir / "out.bin").string()
        << "\", \"wb\");\n  if (!f) return 1;\n  for (i = 0; i < 1000000; ++i) {\n"
        << "    " << type << " y, p, phi;\n    double r;\n"
        << "    s = s * 6364136223846793005ULL + 1442695040888963407ULL;\n"
        << "    r = (double)(s >> 11) * (1.0 / 9007199254740992.0);\n"
        << "    y = (" << type << ")(-0.3 + 3.2 * r);\n"
        << "    ctrl_control(y, &p, &phi);\n"
        << "    { double out[3]; out[0] = (double)y; out[1] = (double)p; out[2] = (double)phi; fwrite(out, sizeof out, 1, f); }\n"
        << "  }\n  fclose(f);\n  return 0;\n}\n";
    for (const std::string flags : {"-Wextra -Wconversion -O2 -march=native -ffp-contract=fast", "-Wextra -Wconversion -O0"}) {
      std::string compile;
      const std::string exe = testing::compile_c99(dir, compile, flags);
      ASSERT_FALSE(exe.empty()) << compile;
      ASSERT_EQ(std::system(exe.c_str()), 0) << exe;
      std::ifstream in(dir / "out.bin", std::ios::binary);
      double row[3];
      long rows = 0, inexact = 0;
      while (in.read(reinterpret_cast<char*>(row), sizeof row)) {
        ++rows;
        const Control<Interval> exact = t.at(Interval(row[0]));
        const std::size_t k = t.segment(row[0]);
        const double push_bound = t.node_rounding(t.push_off(), k, k + 1);
        const double angle_bound = t.node_rounding(t.step_angle(), k, k + 1);
        const auto within = [](double v, const Interval& x, double bound) {
          return v >= x.lower() - bound && v <= x.upper() + bound;
        };
        ASSERT_TRUE(within(row[1], exact.push_off, push_bound)) << type << " " << flags << " at " << row[0];
        ASSERT_TRUE(within(row[2], exact.step_angle, angle_bound)) << type << " " << flags << " at " << row[0];
        if (!boost::numeric::in(row[1], exact.push_off)) ++inexact;
      }
      EXPECT_EQ(rows, 1000000) << type << " " << flags;
      // Float rounding is far wider than the double enclosure: the check sees it.
      if (single) {
        EXPECT_GT(inexact, 100000) << flags;
      }
    }
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ipwalk
