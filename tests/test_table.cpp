#include "ipwalk/table.hpp"

#include <cmath>
#include <limits>
#include <random>

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include "fixtures.hpp"
#include "ipwalk/io.hpp"

namespace ipwalk {
namespace {

ControllerTable three_nodes() { return ControllerTable({0.0, 1.0, 2.0}, {10.0, 4.0, 0.0}, {0.40, 0.20, 0.30}); }

TEST(ControllerTable, InterpolatesLinearlyAndClampsOutside) {
  const ControllerTable t = three_nodes();
  EXPECT_DOUBLE_EQ(t.at(0.5).push_off, 7.0);
  EXPECT_DOUBLE_EQ(t.at(0.5).step_angle, 0.30);
  EXPECT_DOUBLE_EQ(t.at(1.75).push_off, 1.0);
  EXPECT_DOUBLE_EQ(t.at(1.0).push_off, 4.0);
  EXPECT_DOUBLE_EQ(t.at(-0.3).push_off, 10.0);  // clamped below
  EXPECT_DOUBLE_EQ(t.at(-0.3).step_angle, 0.40);
  EXPECT_DOUBLE_EQ(t.at(7.0).push_off, 0.0);  // clamped above
  EXPECT_DOUBLE_EQ(t.at(7.0).step_angle, 0.30);
}

// The steepest slopes are those of the steepest segments (|-6| and |0.2|
// here: the push-off falls 6 over the first rad/s, the angle rises 0.1 over
// the second), rounded outward; a limit below either is not kept.
TEST(ControllerTable, SteepestSlopesAndTheirLimits) {
  const ControllerTable t = three_nodes();
  const Control<double> s = t.steepest();
  EXPECT_GE(s.push_off, 6.0);
  EXPECT_LE(s.push_off, 6.0 + 1e-14);
  EXPECT_GE(s.step_angle, 0.2);
  EXPECT_LE(s.step_angle, 0.2 + 1e-15);
  EXPECT_TRUE(SlopeLimits{}.kept_by(t));
  EXPECT_TRUE((SlopeLimits{6.01, 0.21}).kept_by(t));
  EXPECT_FALSE((SlopeLimits{5.99, std::nullopt}).kept_by(t));
  EXPECT_FALSE((SlopeLimits{std::nullopt, 0.19}).kept_by(t));
  EXPECT_FALSE((SlopeLimits{6.0, 0.2}).kept_by(ControllerTable({0.0, 0.5}, {0.0, 3.1}, {0.3, 0.3})));
}

TEST(ControllerTable, JetInterpolationCarriesTheSlope) {
  using J = ceres::Jet<double, 1>;
  const ControllerTable t = three_nodes();
  const Control<J> u = t.at(J(1.5, 0));
  EXPECT_DOUBLE_EQ(u.push_off.a, 2.0);
  EXPECT_DOUBLE_EQ(u.push_off.v[0], -4.0);
  EXPECT_DOUBLE_EQ(u.step_angle.v[0], 0.1);
  EXPECT_DOUBLE_EQ(t.at(J(3.0, 0)).push_off.v[0], 0.0);
}

TEST(ControllerTable, HullContainsEveryInterpolatedValue) {
  const ControllerTable t = three_nodes();
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> x(-0.5, 2.5), w(0.0, 1.5);
  for (int i = 0; i < 20000; ++i) {
    const double lo = x(rng), hi = lo + w(rng);
    const ControlHull h = t.hull(lo, hi);
    for (int k = 0; k <= 16; ++k) {
      const double y = lo + (hi - lo) * k / 16;
      const Control<double> u = t.at(y);
      ASSERT_TRUE(boost::numeric::in(u.push_off, h.push_off)) << lo << " " << hi << " " << y;
      ASSERT_TRUE(boost::numeric::in(u.step_angle, h.step_angle)) << lo << " " << hi << " " << y;
    }
  }
  // Tight: over [0.5, 1.5] the push-off spans exactly [2, 7] (plus a few ulps).
  const ControlHull h = t.hull(0.5, 1.5);
  EXPECT_NEAR(h.push_off.lower(), 2.0, 1e-12);
  EXPECT_NEAR(h.push_off.upper(), 7.0, 1e-12);
  EXPECT_NEAR(h.step_angle.lower(), 0.20, 1e-12);  // the node inside
}

/// A soundness review's finding: between a large node and one near 0 the
/// double interpolation errs by ulps of the large node, so a hull widened by
/// ulps of its own (tiny) bound missed it by 8.87e-16.
TEST(ControllerTable, HullCoversTheRoundingOfLargeNodesNearZero) {
  const double x0 = 0.5838640025846958, x1 = 1.7831016403259328, p0 = 9.214524191429074, p1 = 1.0443055175278781e-05;
  const ControllerTable t({0.0, x0, x1, 2.5}, {p0, p0, p1, p1}, {0.2, 0.2, 0.3, 0.3});
  const double y = std::nextafter(x1, -std::numeric_limits<double>::infinity());
  const Control<double> u = t.at(y);
  EXPECT_LT(u.push_off, p1) << "the case of the finding: the double result lies below both nodes' hull";
  EXPECT_TRUE(boost::numeric::in(u.push_off, t.hull(y, y).push_off));
  EXPECT_TRUE(boost::numeric::in(u.push_off, t.hull(0.5 * (x0 + x1), y).push_off));
  // Every double evaluation near that end, FMA-contracted or not, lies in the hull.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> near_end(x1 - 1e-6, x1);
  for (int i = 0; i < 100000; ++i) {
    const double at = near_end(rng);
    const double s = (at - x0) / (x1 - x0);
    const double fused = std::fma(p1 - p0, s, p0);
    const ControlHull h = t.hull(at, at);
    ASSERT_TRUE(boost::numeric::in(t.at(at).push_off, h.push_off)) << at;
    ASSERT_TRUE(boost::numeric::in(fused, h.push_off)) << at;
  }
}

/// The float table: nodes rounded to float, and hulls that hold every
/// float evaluation of every float measurement of the range.
TEST(ControllerTable, Binary32HullHoldsFloatEvaluations) {
  const ControllerTable t = three_nodes().in_binary32();
  EXPECT_EQ(t.arithmetic(), Arithmetic::binary32);
  for (double v : t.push_off()) EXPECT_EQ(v, static_cast<double>(static_cast<float>(v)));
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> x(-0.5, 2.5), w(0.0, 0.01);
  const auto& s = t.speeds();
  const auto& p = t.push_off();
  for (int i = 0; i < 20000; ++i) {
    const double lo = x(rng), hi = lo + w(rng);
    const ControlHull h = t.hull(lo, hi);
    for (int k = 0; k <= 8; ++k) {
      const float y = static_cast<float>(lo + (hi - lo) * k / 8);
      float push;
      if (!(y > static_cast<float>(s.front()))) push = static_cast<float>(p.front());
      else if (!(y < static_cast<float>(s.back()))) push = static_cast<float>(p.back());
      else {
        std::size_t j = 0;
        while (j + 2 < s.size() && static_cast<float>(s[j + 1]) <= y) ++j;
        const float a = static_cast<float>(s[j]), b = static_cast<float>(s[j + 1]);
        const float tf = (y - a) / (b - a);
        push = static_cast<float>(p[j]) + (static_cast<float>(p[j + 1]) - static_cast<float>(p[j])) * tf;
      }
      ASSERT_TRUE(boost::numeric::in(static_cast<double>(push), h.push_off)) << lo << " " << hi << " " << y;
    }
  }
  // A double hull would be narrower: the float one is wider by about float ulps.
  const ControlHull h64 = three_nodes().hull(0.7, 0.7), h32 = t.hull(0.7, 0.7);
  EXPECT_GT(boost::numeric::width(h32.push_off), 100 * boost::numeric::width(h64.push_off));
  EXPECT_LT(boost::numeric::width(h32.push_off), 1e-4);
}

TEST(ControllerTable, RejectsBadTables) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ControllerTable({0.0}, {1.0}, {0.2}), InputError);
  EXPECT_THROW(ControllerTable({0.0, 1.0}, {1.0}, {0.2, 0.2}), InputError);
  EXPECT_THROW(ControllerTable({0.0, 1.0, 0.5}, {1.0, 1.0, 1.0}, {0.2, 0.2, 0.2}), InputError);
  EXPECT_THROW(ControllerTable({0.0, 1.0, 1.0}, {1.0, 1.0, 1.0}, {0.2, 0.2, 0.2}), InputError);
  EXPECT_THROW(ControllerTable({0.0, 1.0}, {nan, 1.0}, {0.2, 0.2}), InputError);
  EXPECT_THROW(ControllerTable({0.0, std::numeric_limits<double>::infinity()}, {1.0, 1.0}, {0.2, 0.2}), InputError);
  try {
    ControllerTable({0.0, 1.0, 0.5}, {1.0, 1.0, 1.0}, {0.2, 0.2, 0.2}, "my.csv");
    FAIL() << "accepted decreasing speeds";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("my.csv"), std::string::npos) << what;
    EXPECT_NE(what.find("row 3"), std::string::npos) << what;
    EXPECT_NE(what.find("omega"), std::string::npos) << what;
    EXPECT_NE(what.find("0.5"), std::string::npos) << what;
  }
}

// Issue 7, item 1: node differences that overflow in double precision made a
// falling table "certified"; such tables are refused with the row named.
TEST(ControllerTable, RefusesTablesWhoseSpansOverflow) {
  try {
    ControllerTable({-1e308, 1e308}, {7.096113609688055, 0.0}, {0.37476582363448235, 0.0}, "far.csv");
    FAIL() << "accepted a table whose speed span overflows";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("far.csv"), std::string::npos) << what;
    EXPECT_NE(what.find("row 2"), std::string::npos) << what;
    EXPECT_NE(what.find("overflows"), std::string::npos) << what;
  }
  EXPECT_THROW(ControllerTable({0.0, 1.0}, {-1.7e308, 1.7e308}, {0.2, 0.2}), InputError);
  EXPECT_THROW(ControllerTable({0.0, 1.0}, {0.0, 0.0}, {1.7e308, -1.7e308}), InputError);
}

// Finite but huge spans: the interval evaluation encloses the real-valued
// interpolant, and the double-precision one, at every measured speed.
TEST(ControllerTable, HugeSpansAreEnclosed) {
  for (double far : {1e307, 1e300, 1e200, 1e20}) {
    const ControllerTable t({-far, far}, {7.096113609688055, 0.0}, {0.37476582363448235, 0.0});
    for (double y : {-0.2, 0.0, 1.0, 2.7}) {
      const Control<Interval> u = t.at(Interval(y));
      const Control<double> d = t.at(y);
      EXPECT_TRUE(boost::numeric::in(d.push_off, u.push_off)) << far << " " << y;
      EXPECT_TRUE(boost::numeric::in(d.step_angle, u.step_angle)) << far << " " << y;
      EXPECT_NEAR(boost::numeric::median(u.push_off), 3.548056804844, 1e-9);
      const ControlHull h = t.hull(y, y + 0.5);
      EXPECT_TRUE(boost::numeric::in(d.push_off, h.push_off));
    }
  }
}

TEST(ControllerTable, ChecksActuatorLimits) {
  Limits limits;
  limits.push_off_max = 12.0;
  limits.step_angle_max = 0.5;
  EXPECT_NO_THROW(three_nodes().check_limits(limits));
  EXPECT_THROW(ControllerTable({0.0, 1.0}, {13.0, 1.0}, {0.2, 0.2}).check_limits(limits), InputError);
  EXPECT_THROW(ControllerTable({0.0, 1.0}, {-0.1, 1.0}, {0.2, 0.2}).check_limits(limits), InputError);
  EXPECT_THROW(ControllerTable({0.0, 1.0}, {1.0, 1.0}, {0.2, 0.6}).check_limits(limits), InputError);
}

TEST(TableFormats, CsvAndJsonRoundTripExactly) {
  const ControllerTable t({0.0, 0.1 + 0.2, 1.0 / 3.0}, {0.1, 12.164766188036664, 0.0}, {0.3, 1e-17, 0.5235987755982988});
  const ControllerTable from_csv = table_from_csv(table_to_csv(t), "mem.csv");
  const ControllerTable from_json = table_from_json(table_to_json(t), "mem.json");
  for (const ControllerTable* u : {&from_csv, &from_json}) {
    EXPECT_EQ(u->speeds(), t.speeds());
    EXPECT_EQ(u->push_off(), t.push_off());
    EXPECT_EQ(u->step_angle(), t.step_angle());
  }
}

/// The message of the InputError that reading CSV `text` raises ("" if none).
std::string csv_error(const std::string& text) {
  return testing::input_error_of([&] { table_from_csv(text, "bad.csv"); });
}

/// The message of the InputError that reading JSON `text` raises ("" if none).
std::string json_error(const std::string& text) {
  return testing::input_error_of([&] { table_from_json_text(text, "t.json"); });
}

// Issue 7, item 3: 100,000 levels of nesting used to overflow the stack in
// the error message's dump().
TEST(TableFormats, DeeplyNestedJsonGivesABoundedError) {
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  const std::string e = json_error("{\"omega\": [" + deep + "], \"p\": [0, 1], \"phi\": [0.2, 0.2]}");
  EXPECT_NE(e.find("omega[0]"), std::string::npos) << e.substr(0, 200);
  EXPECT_LT(e.size(), 300u);
  EXPECT_NE(json_error("{\"omega\": " + deep + "}").find("t.json"), std::string::npos);
  const std::string long_string(100000, 'x');
  EXPECT_LT(json_error("{\"omega\": [\"" + long_string + "\"], \"p\": [0], \"phi\": [0]}").size(), 300u);
}

// Issue 7, item 11: as strict as the YAML reader.
TEST(TableFormats, JsonTablesAreStrict) {
  const std::string ok = "{\"omega\": [0, 1], \"p\": [1, 1], \"phi\": [0.2, 0.2]";
  EXPECT_EQ(json_error(ok + "}"), "");
  EXPECT_EQ(json_error(ok + ", \"target\": 1.2, \"name\": \"x\"}"), "");  // a design export's own keys
  EXPECT_EQ(json_error("{\"table\": " + ok + "}, \"anything\": 1}"), "");   // a report holding a table
  EXPECT_NE(json_error(ok + ", \"omega\": [0, 2]}").find("duplicate key 'omega'"), std::string::npos);
  EXPECT_NE(json_error(ok + ", \"extra\": {\"a\": 1, \"a\": 2}}").find("duplicate key 'a'"), std::string::npos);
  EXPECT_NE(json_error(ok + ", \"psi\": [0, 0]}").find("unknown key 'psi'"), std::string::npos);
  EXPECT_NE(json_error("{\"table\": " + ok + ", \"psi\": 1}}").find("unknown key 'table.psi'"), std::string::npos);
  const std::string big = json_error("{\"omega\": [0, 1e400], \"p\": [1, 1], \"phi\": [0.2, 0.2]}");
  EXPECT_NE(big.find("t.json"), std::string::npos) << big;
  EXPECT_NE(big.find("1e400"), std::string::npos) << big;
}

TEST(TableFormats, CsvErrorsNameLineAndColumn) {
  const auto message = csv_error;
  EXPECT_NE(message("speed,p,phi\n0,1,0.2\n").find("header"), std::string::npos);
  EXPECT_NE(message("omega,p,phi\n0,1,0.2\n1,x,0.3\n").find("line 3, column 'p'"), std::string::npos);
  EXPECT_NE(message("omega,p,phi\n0,1\n").find("expected 3 columns"), std::string::npos);
  EXPECT_NE(message("omega,p,phi\n0,1,0.2\n1,nan,0.2\n").find("not finite"), std::string::npos);
  EXPECT_NE(message("").find("bad.csv"), std::string::npos);
}

// Issue 7, item 10: strict CSV numbers (std::from_chars), a BOM accepted,
// and one numbering of lines for parse and validation errors.
TEST(TableFormats, CsvIsStrictAndNamesFileLines) {
  const auto message = csv_error;
  EXPECT_NE(message("omega,p,phi\n0,1,0.2,\n1,1,0.2\n").find("line 2: expected 3 columns"), std::string::npos);
  EXPECT_NE(message("omega,p,phi\n0,1,0.2\n1,1,0.2,,\n").find("line 3: expected 3 columns"), std::string::npos);
  EXPECT_NE(message("omega,p,phi\n0,1,\n1,1,0.2\n").find("line 2, column 'phi': not a number: ''"), std::string::npos);
  EXPECT_NE(message("omega,p,phi\n0,0x1p3,0.2\n1,1,0.2\n").find("column 'p': not a number: '0x1p3'"), std::string::npos);
  EXPECT_NE(message("omega,p,phi\n0,1,0.2\n1,1e400,0.2\n").find("line 3, column 'p': '1e400' is out of range"),
            std::string::npos);
  EXPECT_NE(message("omega,p,phi\n0,1,0.2\n1,1 2,0.2\n").find("not a number: '1 2'"), std::string::npos);
  EXPECT_NE(message("omega,p,phi\n0,1\x01,0.2\n1,1,0.2\n").find("'1\\x01'"), std::string::npos);
  EXPECT_NE(message("\xEF\xBB\xBFomega;p;phi\n").find("got 'omega;p;phi'"), std::string::npos);
  // Validation errors name the same file line as parse errors (and the row).
  const std::string decreasing = message("# a comment\nomega,p,phi\n\n0,1,0.2\n1,1,0.2\n0.5,1,0.2\n");
  EXPECT_NE(decreasing.find("line 6 (row 3), column 'omega' = 0.5"), std::string::npos) << decreasing;
  // Accepted: a UTF-8 BOM, CRLF, spaces, a leading '+', exponents.
  const ControllerTable t = table_from_csv("\xEF\xBB\xBFomega, p, phi\r\n0, +1.5, 2e-1\r\n1.0,1,.3\r\n", "ok.csv");
  EXPECT_EQ(t.push_off(), (std::vector<double>{1.5, 1.0}));
  EXPECT_EQ(t.step_angle(), (std::vector<double>{0.2, 0.3}));
}

}  // namespace
}  // namespace ipwalk
