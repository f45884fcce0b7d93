#include "ipwalk/refine.hpp"

#include <gtest/gtest.h>

#include "fixtures.hpp"

namespace ipwalk {
namespace {

TEST(Refine, CornerObjectiveIsTheSumOverDmax) {
  const Config c = testing::paper_config();
  const Disturbance& d = c.disturbance;
  const double measured = 1.0, target = 1.2;
  const Control<double> u{5.0, 0.3};
  double sum = 0.0;
  for (double sl : {-1, 1})
    for (double sp : {-1, 1})
      for (double sa : {-1, 1})
        for (double sw : {-1, 1}) {
          const Step<double> s = step(measured + sw * d.speed, u.push_off + sp * d.push_off, u.step_angle + sa * d.step_angle,
                                      c.walker.leg_length + sl * d.leg_length, c.walker);
          sum += (s.speed_next - target) * (s.speed_next - target);
        }
  EXPECT_NEAR(corner_objective(c, measured, target, u), sum, 1e-12);
}

TEST(Refine, LowersTheObjectiveAndStaysInTheBox) {
  const Config c = testing::paper_config();
  const double measured = 0.9, target = 1.2786711852544423;
  const Control<double> start{4.0, 0.25};
  const ControlBox box{2.0, 9.0, 0.15, 0.35};
  const Control<double> r = refine_node(c, measured, target, start, box);
  EXPECT_LT(corner_objective(c, measured, target, r), 0.5 * corner_objective(c, measured, target, start));
  EXPECT_GE(r.push_off, box.push_off_lo);
  EXPECT_LE(r.push_off, box.push_off_hi);
  EXPECT_GE(r.step_angle, box.step_angle_lo);
  EXPECT_LE(r.step_angle, box.step_angle_hi);
  // A local minimum inside the box: small moves do not improve it.
  const double best = corner_objective(c, measured, target, r);
  for (double dp : {-0.05, 0.05})
    for (double da : {-0.002, 0.002}) {
      const Control<double> moved{std::clamp(r.push_off + dp, box.push_off_lo, box.push_off_hi),
                                  std::clamp(r.step_angle + da, box.step_angle_lo, box.step_angle_hi)};
      EXPECT_GE(corner_objective(c, measured, target, moved), best - 1e-9);
    }
}

TEST(Refine, DegenerateBoxKeepsTheControl) {
  const Config c = testing::paper_config();
  const Control<double> start{4.0, 0.25};
  const Control<double> r = refine_node(c, 0.9, 1.2, start, {4.0, 4.0, 0.25, 0.25});
  EXPECT_EQ(r.push_off, 4.0);
  EXPECT_EQ(r.step_angle, 0.25);
  // A box degenerate in push-off only moves the step angle.
  const Control<double> s = refine_node(c, 0.9, 1.2, start, {4.0, 4.0, 0.1, 0.4});
  EXPECT_EQ(s.push_off, 4.0);
  EXPECT_NE(s.step_angle, 0.25);
}

}  // namespace
}  // namespace ipwalk
