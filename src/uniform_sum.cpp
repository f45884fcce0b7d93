// The CDF of a sum of independent uniform variables (detail/uniform_sum.hpp).
#include "ipwalk/detail/uniform_sum.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "ipwalk/interval.hpp"

namespace ipwalk::detail {

UniformSum::UniformSum(const double* widths, int count) : n_(count) {
  if (n_ < 0 || n_ > kMaxTerms) throw std::invalid_argument("UniformSum: more than 4 widths");
  subsets_ = 1 << n_;
  Interval total(0.0), product(1.0);
  for (int i = 0; i < n_; ++i) {
    const double a = widths[i];
    if (!(a > 0.0) || !std::isfinite(a)) throw std::invalid_argument("UniformSum: a width is not positive and finite");
    total += Interval(a);
    product *= Interval(a);
  }
  total_ = total.upper();
  for (int s = 0; s < subsets_; ++s) {
    double sum = 0.0, sign = 1.0;
    for (int i = 0; i < n_; ++i)
      if (s & (1 << i)) {
        sum += widths[i];
        sign = -sign;
      }
    shift_[static_cast<std::size_t>(s)] = sum;
    sign_[static_cast<std::size_t>(s)] = sign;
  }
  // Subsets by increasing shift: cdf stops at the first that s does not pass
  // (a rounded s - shift is monotone in shift, and the error bound below
  // holds for any order of the terms).
  std::array<int, 1 << kMaxTerms> order{};
  for (int s = 0; s < subsets_; ++s) order[static_cast<std::size_t>(s)] = s;
  std::sort(order.begin(), order.begin() + subsets_, [&](int x, int y) {
    return shift_[static_cast<std::size_t>(x)] < shift_[static_cast<std::size_t>(y)];
  });
  const auto shift = shift_, sign = sign_;
  for (int s = 0; s < subsets_; ++s) {
    shift_[static_cast<std::size_t>(s)] = shift[static_cast<std::size_t>(order[static_cast<std::size_t>(s)])];
    sign_[static_cast<std::size_t>(s)] = sign[static_cast<std::size_t>(order[static_cast<std::size_t>(s)])];
  }
  if (n_ == 0) return;
  double factorial = 1.0;
  for (int i = 2; i <= n_; ++i) factorial *= i;
  scale_ = 1.0 / (factorial * product.lower());
  // Rounding error of cdf(s), s exact, 0 < s < sum a: each s - sum_S a_i is
  // off by at most n u A (A = sum a, u = 2^-53) and lies in [0, A]; its n-th
  // power then by at most (n^2 + n) u A^n; the 2^n signed terms add at most
  // 2^n u 2^n A^n more. The sum is scaled by 1 / (n! prod a) (relative error
  // (n + 2) u, on a value <= 1 after clamping). Doubled for margin.
  const double u = 0x1p-53;
  const double a_n = std::pow(total.upper(), n_);
  const double subsets = static_cast<double>(subsets_);
  const double terms = subsets * (n_ * n_ + n_ + subsets + 4);
  error_ = OutwardRounding::up(2.0 * (terms * u * a_n / (factorial * product.lower()) + (n_ + 4) * u));
}

double UniformSum::cdf(double s) const {
  if (n_ == 0) return s >= 0.0 ? 1.0 : 0.0;
  if (!(s > 0.0)) return 0.0;
  if (s >= total_) return 1.0;
  double acc = 0.0;
  for (int k = 0; k < subsets_; ++k) {
    const double d = s - shift_[static_cast<std::size_t>(k)];
    if (d <= 0.0) break;  // and every later subset's too (sorted shifts)
    double p = d;
    for (int i = 1; i < n_; ++i) p *= d;
    acc += sign_[static_cast<std::size_t>(k)] * p;
  }
  const double f = acc * scale_;
  return f < 0.0 ? 0.0 : f > 1.0 ? 1.0 : f;
}

namespace {

/// The signed terms of one subset added to acc[i]: (s_i - shift)_+^N. A term
/// the scalar loop stops before (s_i - shift <= 0) adds +-0 here, which
/// leaves acc[i] (never -0) unchanged.
template <int N>
void add_terms(const double* s, double* acc, std::size_t count, double shift, double sign) {
  for (std::size_t i = 0; i < count; ++i) {
    const double d = std::max(s[i] - shift, 0.0);
    double p = d;  // d^N, multiplied in the scalar loop's order
    if constexpr (N > 1) p *= d;
    if constexpr (N > 2) p *= d;
    if constexpr (N > 3) p *= d;
    acc[i] += sign * p;
  }
}

}  // namespace

void UniformSum::cdf(const double* s, double* out, std::size_t count) const {
  if (n_ == 0) {
    for (std::size_t i = 0; i < count; ++i) out[i] = cdf(s[i]);
    return;
  }
  for (std::size_t i = 0; i < count; ++i) out[i] = 0.0;
  // Points before `start` add nothing from subset k on (s - shift <= 0 for
  // this shift, so for every later, larger one): for increasing s, each
  // subset's loop runs over the points whose scalar loop reaches it.
  std::size_t start = 0;
  for (int k = 0; k < subsets_; ++k) {
    const double shift = shift_[static_cast<std::size_t>(k)], sign = sign_[static_cast<std::size_t>(k)];
    while (start < count && !(s[start] - shift > 0.0)) ++start;
    const std::size_t rest = count - start;
    switch (n_) {
      case 1: add_terms<1>(s + start, out + start, rest, shift, sign); break;
      case 2: add_terms<2>(s + start, out + start, rest, shift, sign); break;
      case 3: add_terms<3>(s + start, out + start, rest, shift, sign); break;
      default: add_terms<4>(s + start, out + start, rest, shift, sign); break;
    }
  }
  for (std::size_t i = 0; i < count; ++i) {
    const double f = out[i] * scale_;
    out[i] = !(s[i] > 0.0) ? 0.0 : s[i] >= total_ ? 1.0 : f < 0.0 ? 0.0 : f > 1.0 ? 1.0 : f;
  }
}

}  // namespace ipwalk::detail
