// Internal: the Monte Carlo simulator's vector path, runs side by side in the
// lanes of AVX2 registers (src/simulate_avx2.cpp, the one translation unit
// built with -mavx2). The closed loop is the templated code of the scalar
// path instantiated on a SIMD scalar type: measured_speed and applied_inputs
// (simulate.hpp), ControllerTable::interpolate (table.hpp), the step map
// (model.hpp), splitmix64_mix (parallel.hpp); per lane only the table's
// segment is found by a branch-free binary search (the segment
// ControllerTable::segment finds). Each lane's +, -, *, /, sqrt are the IEEE
// double operations of the scalar path and its random numbers are the same
// bits; only cos and sin (SLEEF's u10, within 1 ulp) may differ from the C
// library's by about an ulp.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "ipwalk/detail/parallel.hpp"
#include "ipwalk/model.hpp"
#include "ipwalk/simulate.hpp"

namespace ipwalk::detail {

/// Runs side by side: two AVX2 registers of 4 doubles (two independent
/// chains of long-latency operations keep the units busy).
inline constexpr std::size_t kLanes = 8;

/// A controller table as plain arrays (ControllerTable's columns).
struct LaneTable {
  const double* speeds;
  const double* push_off;
  const double* step_angle;
  std::size_t size;
};
LaneTable lane_table(const ControllerTable& table);

/// True when this build has the vector path and the CPU can run it (AVX2).
bool vector_path_available();

/// closed_loop_step(table, walker, speed[l], d[l]) for every lane, evaluated
/// once on all lanes. Only call it when vector_path_available() (it throws
/// std::logic_error in a build without it).
std::array<Step<double>, kLanes> closed_loop_step_lanes(const LaneTable& table, const Walker& walker,
                                                       const std::array<double, kLanes>& speed,
                                                       const std::array<DisturbanceSample<double>, kLanes>& d);

/// One run of a block: its random stream's key, start speed and leg error.
struct LaneRun {
  std::uint64_t key;   ///< draw c of the run is splitmix64_mix(key + (c + 1) * kSplitMixGamma)
  double start_speed;
  double leg_length;   ///< dl of the run
};
/// Where a run ended.
struct LaneOutcome {
  long long steps = 0;
  int fall = -1;  ///< the FailureMode of its fall, -1: none
  double final_speed = 0.0;
};
/// Draw counter of step k's errors (0: start speed, 1: dl).
inline constexpr std::uint64_t kFirstStepDraw = 2;

/// `count` (<= kLanes) runs of `steps` closed-loop steps side by side: step k
/// draws dp, dphi, dw from 21-bit fields (0, 21, 42) of draw kFirstStepDraw + k.
void run_lanes(const LaneTable& table, const Walker& walker, const Disturbance& box, int steps,
               const LaneRun* runs, std::size_t count, LaneOutcome* out);

}  // namespace ipwalk::detail
