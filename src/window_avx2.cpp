// The design engine's vector path (detail/window_lanes.hpp): push-off windows
// at four neighbouring grid angles in the lanes of one AVX2 register. Built
// with -mavx2 (CMake); window.cpp, built without it, checks the CPU before
// calling in. Everything here but the header's function has internal linkage,
// and the only templates instantiated are on the local SIMD type, so no AVX2
// copy of an inline function shared with other translation units is emitted
// (a linker could otherwise pick it for the scalar code).
#include <immintrin.h>

#include <span>

#include "ipwalk/detail/window_lanes.hpp"
#include "ipwalk/window.hpp"

namespace ipwalk::detail {
namespace {

/// Four doubles with the IEEE operations of the scalar path, lane by lane.
struct Lane4 {
  __m256d v;
  Lane4() = default;
  Lane4(double x) : v(_mm256_set1_pd(x)) {}  // implicit: constant<T>(x)
  explicit Lane4(__m256d x) : v(x) {}
};

inline Lane4 operator-(const Lane4& a) { return Lane4(_mm256_xor_pd(a.v, _mm256_set1_pd(-0.0))); }  // the sign flipped
inline Lane4 operator+(const Lane4& a, const Lane4& b) { return Lane4(_mm256_add_pd(a.v, b.v)); }
inline Lane4 operator-(const Lane4& a, const Lane4& b) { return Lane4(_mm256_sub_pd(a.v, b.v)); }
inline Lane4 operator*(const Lane4& a, const Lane4& b) { return Lane4(_mm256_mul_pd(a.v, b.v)); }
inline Lane4 operator/(const Lane4& a, const Lane4& b) { return Lane4(_mm256_div_pd(a.v, b.v)); }
inline Lane4 sqrt(const Lane4& a) { return Lane4(_mm256_sqrt_pd(a.v)); }
/// std::max's choice, NaN included: (a < b) ? b : a.
inline Lane4 max(const Lane4& a, const Lane4& b) { return Lane4(_mm256_blendv_pd(a.v, b.v, _mm256_cmp_pd(a.v, b.v, _CMP_LT_OQ))); }
/// std::min's: (b < a) ? b : a.
inline Lane4 min(const Lane4& a, const Lane4& b) { return Lane4(_mm256_blendv_pd(a.v, b.v, _mm256_cmp_pd(b.v, a.v, _CMP_LT_OQ))); }
/// The targets' speeds are the same in every lane: the first lane's say it.
inline bool same_value(const Lane4& a, const Lane4& b) { return _mm256_cvtsd_f64(a.v) == _mm256_cvtsd_f64(b.v); }

StepGeometry<Lane4> geometry_at(const CornerColumns& c, std::size_t first) {
  const auto at = [&](const double* column) { return Lane4(_mm256_loadu_pd(column + first)); };
  return {at(c.drop),     at(c.cos_twice),       at(c.sin_twice), at(c.flight_limit),
          at(c.mass_leg), at(c.fall_back_limit), at(c.push_gain)};
}

}  // namespace

bool window_lanes_available() { return __builtin_cpu_supports("avx2"); }

FourRanges push_off_ranges_lanes(const CornerColumns* corners, std::size_t first,
                                 const SpeedTarget<double>* targets, std::size_t target_count, double push_error,
                                 double heel_margin, double push_off_max) {
  SpeedTarget<Lane4> lanes[kLaneTargets];
  const std::size_t n = target_count < kLaneTargets ? target_count : kLaneTargets;
  for (std::size_t i = 0; i < n; ++i) {
    lanes[i] = {Lane4(targets[i].speed_lo), Lane4(targets[i].speed_hi), Lane4(targets[i].next_lo),
                Lane4(targets[i].next_hi)};
  }
  const std::span<const SpeedTarget<Lane4>> all(lanes, n);
  const Lane4 error(push_error), margin(heel_margin);
  // push_off_range, lane by lane: a lane is done (empty) where eq. 4 fails
  // or the range empties.
  __m256d lo = _mm256_setzero_pd(), hi = _mm256_set1_pd(push_off_max);
  __m256d done = _mm256_setzero_pd();
  // (Plain arrays and pointers here, no standard containers of doubles: see the top.)
  constexpr std::size_t kOrder[4] = {0, 3, 1, 2};  // push_off_range's
  for (const std::size_t c : kOrder) {
    const PushOffWindow<Lane4> w = push_off_window(all, error, margin, geometry_at(corners[c], first));
    done = _mm256_or_pd(done, _mm256_cmp_pd(w.flight_early.v, _mm256_setzero_pd(), _CMP_NGT_UQ));
    lo = max(Lane4(lo), w.least).v;
    hi = min(Lane4(hi), w.most).v;
    done = _mm256_or_pd(done, _mm256_cmp_pd(lo, hi, _CMP_NLE_UQ));  // !(lo <= hi)
    if (_mm256_movemask_pd(done) == 0xF) break;
  }
  lo = _mm256_blendv_pd(lo, _mm256_set1_pd(1.0), done);
  hi = _mm256_blendv_pd(hi, _mm256_setzero_pd(), done);
  FourRanges out;
  _mm256_storeu_pd(out.lo, lo);
  _mm256_storeu_pd(out.hi, hi);
  return out;
}

}  // namespace ipwalk::detail
