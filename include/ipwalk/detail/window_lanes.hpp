// Internal: the design engine's push-off windows at four neighbouring grid
// angles at once, in the lanes of an AVX2 register (src/window_avx2.cpp, built
// with -mavx2 and entered only after a run-time CPU check). The code is
// push_off_window (window.hpp) instantiated on a SIMD scalar type; each lane's
// +, -, *, /, sqrt, min and max are those of the scalar path, so every lane's
// range is push_off_range's bit for bit (tests/test_window.cpp).
#pragma once

#include <cstddef>

#include "ipwalk/model.hpp"
#include "ipwalk/window.hpp"

namespace ipwalk::detail {

/// One corner of the disturbance box at every grid angle, field by field
/// (StepGeometry's fields, each an array over the angles).
struct CornerColumns {
  const double* drop;
  const double* cos_twice;
  const double* sin_twice;
  const double* flight_limit;
  const double* mass_leg;
  const double* fall_back_limit;
  const double* push_gain;
};

/// The commanded push-offs [lo[l], hi[l]] that serve every target at grid
/// angle first + l, for l = 0..3, at the four corners `corners[0..3]`
/// (WindowModel's order); empty (lo = 1, hi = 0) where none does.
struct FourRanges {
  double lo[4], hi[4];
};

/// True when this build has the vector path and the CPU can run it (AVX2).
bool window_lanes_available();

/// Only call it when window_lanes_available() (it throws std::logic_error in a
/// build without it). `targets` must hold 1 to kLaneTargets targets; the
/// columns must hold angles first..first + 3.
inline constexpr std::size_t kLaneTargets = 64;
FourRanges push_off_ranges_lanes(const CornerColumns* corners, std::size_t first,
                                 const SpeedTarget<double>* targets, std::size_t target_count, double push_error,
                                 double heel_margin, double push_off_max);

}  // namespace ipwalk::detail
