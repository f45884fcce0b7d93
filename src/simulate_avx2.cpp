// The simulator's vector path (detail/simulate_lanes.hpp): 8 runs in the
// lanes of AVX2 registers. The one translation unit built with -mavx2
// (CMake); simulate.cpp, built without it, checks the CPU before calling in.
// Everything here but the header's functions has internal linkage, and the
// only templates instantiated are on the local SIMD types, so no AVX2 copy of
// an inline function shared with other translation units is emitted (a
// linker could otherwise pick it for the scalar code).
#include <immintrin.h>
#include <sleef.h>

#include "ipwalk/detail/simulate_lanes.hpp"

namespace ipwalk::detail {
namespace {

/// AVX2 registers side by side: the closed loop is a chain of long-latency
/// operations (sqrt, division, cos), so two independent chains keep the
/// units busy. kLanes = 4 kRegisters.
constexpr int kRegisters = static_cast<int>(kLanes / 4);
static_assert(kLanes == 4 * kRegisters);

/// A SIMD scalar type for the templated closed loop: kLanes doubles,
/// lane-wise IEEE arithmetic, the hardware sqrt, SLEEF's cos/sin (u10:
/// within 1 ulp).
struct Lanes {
  __m256d v[kRegisters];
  Lanes() = default;
  Lanes(double x) {  // implicit: constant<T>(x) and mixed double arithmetic
    for (int r = 0; r < kRegisters; ++r) v[r] = _mm256_set1_pd(x);
  }
};

template <typename Op>
inline Lanes lanewise(const Lanes& a, const Lanes& b, Op op) {
  Lanes out;
  for (int r = 0; r < kRegisters; ++r) out.v[r] = op(a.v[r], b.v[r]);
  return out;
}
template <typename Op>
inline Lanes lanewise(const Lanes& a, Op op) {
  Lanes out;
  for (int r = 0; r < kRegisters; ++r) out.v[r] = op(a.v[r]);
  return out;
}
inline Lanes operator+(const Lanes& a, const Lanes& b) { return lanewise(a, b, [](__m256d x, __m256d y) { return _mm256_add_pd(x, y); }); }
inline Lanes operator-(const Lanes& a, const Lanes& b) { return lanewise(a, b, [](__m256d x, __m256d y) { return _mm256_sub_pd(x, y); }); }
inline Lanes operator*(const Lanes& a, const Lanes& b) { return lanewise(a, b, [](__m256d x, __m256d y) { return _mm256_mul_pd(x, y); }); }
inline Lanes operator/(const Lanes& a, const Lanes& b) { return lanewise(a, b, [](__m256d x, __m256d y) { return _mm256_div_pd(x, y); }); }
inline Lanes sqrt(const Lanes& a) { return lanewise(a, [](__m256d x) { return _mm256_sqrt_pd(x); }); }
inline Lanes cos(const Lanes& a) { return lanewise(a, [](__m256d x) { return Sleef_cosd4_u10avx2(x); }); }
inline Lanes sin(const Lanes& a) { return lanewise(a, [](__m256d x) { return Sleef_sind4_u10avx2(x); }); }

/// kLanes 64-bit words: the operations splitmix64_mix needs (wrapping, as uint64_t).
struct Words {
  __m256i v[kRegisters];
  Words() = default;
  explicit Words(std::uint64_t x) {
    for (int r = 0; r < kRegisters; ++r) v[r] = _mm256_set1_epi64x(static_cast<long long>(x));
  }
};
template <typename Op>
inline Words wordwise(const Words& a, const Words& b, Op op) {
  Words out;
  for (int r = 0; r < kRegisters; ++r) out.v[r] = op(a.v[r], b.v[r]);
  return out;
}
inline Words operator+(const Words& a, const Words& b) { return wordwise(a, b, [](__m256i x, __m256i y) { return _mm256_add_epi64(x, y); }); }
inline Words operator^(const Words& a, const Words& b) { return wordwise(a, b, [](__m256i x, __m256i y) { return _mm256_xor_si256(x, y); }); }
inline Words operator>>(const Words& a, int shift) {
  Words out;
  for (int r = 0; r < kRegisters; ++r) out.v[r] = _mm256_srli_epi64(a.v[r], shift);
  return out;
}
/// The low 64 bits of the product, from 32-bit halves (AVX2 has no 64-bit multiply).
inline Words operator*(const Words& a, const Words& b) {
  return wordwise(a, b, [](__m256i x, __m256i y) {
    const __m256i low = _mm256_mul_epu32(x, y);
    const __m256i cross = _mm256_add_epi64(_mm256_mul_epu32(x, _mm256_srli_epi64(y, 32)),
                                           _mm256_mul_epu32(_mm256_srli_epi64(x, 32), y));
    return _mm256_add_epi64(low, _mm256_slli_epi64(cross, 32));
  });
}

/// Uniform on [-1, 1) from the 21-bit field of `bits` at `shift`, as the
/// scalar path's RunStream: the field (exact as a double) * 2^-20 - 1.
inline Lanes symmetric_unit(const Words& bits, int shift) {
  Lanes level;
  const __m256d two52 = _mm256_set1_pd(0x1.0p52);
  for (int r = 0; r < kRegisters; ++r) {
    const __m256i field = _mm256_and_si256(_mm256_srli_epi64(bits.v[r], shift), _mm256_set1_epi64x((1LL << 21) - 1));
    // An integer below 2^52 in the mantissa of 2^52, minus 2^52: the integer, exactly.
    level.v[r] = _mm256_sub_pd(_mm256_castsi256_pd(_mm256_or_si256(field, _mm256_castpd_si256(two52))), two52);
  }
  return level * Lanes(0x1.0p-20) - Lanes(1.0);
}

/// Lane indices, one register of 4 per register of Lanes.
struct Indices {
  __m256i v[kRegisters];
};
inline Lanes gather(const double* base, const Indices& index) {
  Lanes out;
  for (int r = 0; r < kRegisters; ++r) out.v[r] = _mm256_i64gather_pd(base, index.v[r], 8);
  return out;
}
inline Indices plus(const Indices& a, long long n) {
  Indices out;
  for (int r = 0; r < kRegisters; ++r) out.v[r] = _mm256_add_epi64(a.v[r], _mm256_set1_epi64x(n));
  return out;
}

/// ControllerTable::at on every lane: the segment ControllerTable::segment
/// finds (the number of inner nodes at or below the measured speed, by a
/// branch-free binary search), the table's own interpolation, the end values
/// outside (the same tests: !(m > first speed), then !(m < last speed)).
Control<Lanes> table_at(const LaneTable& table, const Lanes& measured) {
  const double* inner = table.speeds + 1;
  std::size_t length = table.size - 2;
  Indices k;
  for (int r = 0; r < kRegisters; ++r) k.v[r] = _mm256_setzero_si256();
  while (length > 1) {
    const std::size_t half = length / 2;
    const Indices probe = plus(k, static_cast<long long>(half));
    const Lanes node = gather(inner, probe);
    for (int r = 0; r < kRegisters; ++r) {
      const __m256d at_or_below = _mm256_cmp_pd(node.v[r], measured.v[r], _CMP_LE_OQ);
      k.v[r] = _mm256_blendv_epi8(k.v[r], probe.v[r], _mm256_castpd_si256(at_or_below));
    }
    length -= half;
  }
  if (length == 1) {
    const Lanes node = gather(inner, k);
    for (int r = 0; r < kRegisters; ++r) {
      const __m256d at_or_below = _mm256_cmp_pd(node.v[r], measured.v[r], _CMP_LE_OQ);
      k.v[r] = _mm256_sub_epi64(k.v[r], _mm256_castpd_si256(at_or_below));  // true lanes are all ones: -(-1) = +1
    }
  }
  const Indices next = plus(k, 1);
  Control<Lanes> u = ControllerTable::interpolate(measured, gather(table.speeds, k), gather(table.speeds, next),
                                                  gather(table.push_off, k), gather(table.push_off, next),
                                                  gather(table.step_angle, k), gather(table.step_angle, next));
  const std::size_t last = table.size - 1;
  for (int r = 0; r < kRegisters; ++r) {
    const __m256d above = _mm256_cmp_pd(measured.v[r], _mm256_set1_pd(table.speeds[last]), _CMP_NLT_UQ);
    const __m256d below = _mm256_cmp_pd(measured.v[r], _mm256_set1_pd(table.speeds[0]), _CMP_NGT_UQ);
    const auto clamp = [&](__m256d& x, const double* column) {
      x = _mm256_blendv_pd(x, _mm256_set1_pd(column[last]), above);
      x = _mm256_blendv_pd(x, _mm256_set1_pd(column[0]), below);
    };
    clamp(u.push_off.v[r], table.push_off);
    clamp(u.step_angle.v[r], table.step_angle);
  }
  return u;
}

/// closed_loop_step on the lanes: the scalar path's templates on Lanes.
Step<Lanes> closed_loop(const LaneTable& table, const Walker& walker, const Lanes& speed,
                        const DisturbanceSample<Lanes>& d) {
  const Lanes measured = measured_speed(speed, d);
  const AppliedStep<Lanes> a = applied_inputs(measured, table_at(table, measured), walker, d);
  return step(speed, a.push_off, a.step_angle, a.leg_length, walker);
}

/// Bit l: lane l's margin is > 0 (false for NaN, as first_failure).
inline unsigned positive(const Lanes& x) {
  unsigned bits = 0;
  for (int r = 0; r < kRegisters; ++r) {
    bits |= static_cast<unsigned>(_mm256_movemask_pd(_mm256_cmp_pd(x.v[r], _mm256_setzero_pd(), _CMP_GT_OQ))) << (4 * r);
  }
  return bits;
}

inline Lanes load(const double* x) {
  Lanes out;
  for (int r = 0; r < kRegisters; ++r) out.v[r] = _mm256_loadu_pd(x + 4 * r);
  return out;
}
inline void store(const Lanes& x, double* out) {
  for (int r = 0; r < kRegisters; ++r) _mm256_storeu_pd(out + 4 * r, x.v[r]);
}

}  // namespace

std::array<Step<double>, kLanes> closed_loop_step_lanes(const LaneTable& table, const Walker& walker,
                                                       const std::array<double, kLanes>& speed,
                                                       const std::array<DisturbanceSample<double>, kLanes>& d) {
  double column[4][kLanes];
  for (std::size_t l = 0; l < kLanes; ++l) {
    column[0][l] = d[l].leg_length;
    column[1][l] = d[l].push_off;
    column[2][l] = d[l].step_angle;
    column[3][l] = d[l].speed;
  }
  const DisturbanceSample<Lanes> dl{load(column[0]), load(column[1]), load(column[2]), load(column[3])};
  const Step<Lanes> s = closed_loop(table, walker, load(speed.data()), dl);
  std::array<Step<double>, kLanes> out;
  const auto put = [&](const Lanes& x, auto field) {
    double lanes[kLanes];
    store(x, lanes);
    for (std::size_t l = 0; l < kLanes; ++l) field(out[l]) = lanes[l];
  };
  put(s.speed_minus, [](Step<double>& o) -> double& { return o.speed_minus; });
  put(s.speed_plus, [](Step<double>& o) -> double& { return o.speed_plus; });
  put(s.speed_next, [](Step<double>& o) -> double& { return o.speed_next; });
  for (std::size_t m = 0; m < kFailureModeCount; ++m) {
    put(s.margins[m], [m](Step<double>& o) -> double& { return o.margins[m]; });
  }
  return out;
}

void run_lanes(const LaneTable& table, const Walker& walker, const Disturbance& box, int steps,
               const LaneRun* runs, std::size_t count, LaneOutcome* out) {
  // Lanes past the last run step from a harmless state and are never read.
  std::uint64_t keys[kLanes] = {};
  double start[kLanes], legs[kLanes] = {};
  for (std::size_t l = 0; l < kLanes; ++l) start[l] = 1.0;
  for (std::size_t l = 0; l < count; ++l) {
    keys[l] = runs[l].key;
    start[l] = runs[l].start_speed;
    legs[l] = runs[l].leg_length;
  }
  Words key;
  for (int r = 0; r < kRegisters; ++r) key.v[r] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(keys + 4 * r));
  Lanes speed = load(start);
  DisturbanceSample<Lanes> d{load(legs), Lanes(0.0), Lanes(0.0), Lanes(0.0)};
  const Lanes push_error(box.push_off), angle_error(box.step_angle), speed_error(box.speed);
  unsigned walking = (1u << count) - 1;
  for (int k = 0; k < steps && walking != 0; ++k) {
    const std::uint64_t counter = kFirstStepDraw + static_cast<std::uint64_t>(k);
    const Words bits = splitmix64_mix(key + Words(kSplitMixGamma * (counter + 1)));
    d.push_off = push_error * symmetric_unit(bits, 0);
    d.step_angle = angle_error * symmetric_unit(bits, 21);
    d.speed = speed_error * symmetric_unit(bits, 42);
    const Step<Lanes> s = closed_loop(table, walker, speed, d);
    unsigned safe[kFailureModeCount];
    for (std::size_t m = 0; m < kFailureModeCount; ++m) safe[m] = positive(s.margins[m]);
    const unsigned ok = safe[0] & safe[1] & safe[2] & safe[3];
    if (const unsigned fallen = walking & ~ok; fallen != 0) {
      for (std::size_t l = 0; l < count; ++l) {
        if (!(fallen >> l & 1u)) continue;
        out[l].steps = k + 1;
        for (std::size_t m = 0; m < kFailureModeCount; ++m) {
          if (!(safe[m] >> l & 1u)) {  // the first failing mode, in FailureMode order
            out[l].fall = static_cast<int>(m);
            break;
          }
        }
      }
      walking &= ok;
    }
    // Walking lanes take the next speed; fallen ones keep their last.
    for (int r = 0; r < kRegisters; ++r) {
      const __m256i take = _mm256_cmpgt_epi64(
          _mm256_and_si256(_mm256_set1_epi64x(ok >> (4 * r)), _mm256_setr_epi64x(1, 2, 4, 8)), _mm256_setzero_si256());
      speed.v[r] = _mm256_blendv_pd(speed.v[r], s.speed_next.v[r], _mm256_castsi256_pd(take));
    }
  }
  double final_speed[kLanes];
  store(speed, final_speed);
  for (std::size_t l = 0; l < count; ++l) {
    if (walking >> l & 1u) {
      out[l].steps = steps;
      out[l].final_speed = final_speed[l];
    }
  }
}

}  // namespace ipwalk::detail
