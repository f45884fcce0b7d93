// Internal: the distribution of a sum of independent uniform variables, with
// a proved bound on the rounding error of its evaluation (markov_linear.cpp).
#pragma once

#include <array>
#include <cstddef>
#include <vector>

namespace ipwalk::detail {

/// The law of V_1 + ... + V_n, V_i independent and uniform on [0, a_i], a_i
/// > 0, n <= kMaxTerms: its CDF by inclusion-exclusion (the Irwin-Hall
/// formula for unequal widths),
///   F(s) = sum over subsets S of (-1)^|S| (s - sum_S a_i)_+^n / (n! prod a_i),
/// evaluated in double precision. The formula cancels where one width is
/// much smaller than the others, so the error bound grows as
/// (sum a_i)^n / (n! prod a_i): callers keep such a width out of the sum (as a
/// shift) when error() is too large.
class UniformSum {
 public:
  static constexpr int kMaxTerms = 4;
  /// Throws std::invalid_argument for more than kMaxTerms widths or a width
  /// that is not positive and finite. No widths: the point mass at 0.
  explicit UniformSum(const std::vector<double>& widths) : UniformSum(widths.data(), static_cast<int>(widths.size())) {}
  UniformSum(const double* widths, int count);
  UniformSum() = default;  ///< no widths

  /// F(s) in double precision, clamped to [0, 1]; exactly 0 for s <= 0 and
  /// exactly 1 for s >= total() (n = 0: 1 for s >= 0, else 0).
  double cdf(double s) const;
  /// cdf(s[i]) into out[i] for i < count, bitwise the scalar values: the
  /// same terms in the same order, a loop the compiler can vectorise.
  void cdf(const double* s, double* out, std::size_t count) const;
  /// A bound on |cdf(s) - F(s)| for every s (0 for n = 0).
  double error() const { return error_; }
  /// An upper bound on sum a_i: above it F is exactly 1.
  double total() const { return total_; }
  int terms() const { return n_; }

 private:
  int n_ = 0;
  int subsets_ = 1;
  double total_ = 0.0, scale_ = 1.0, error_ = 0.0;
  std::array<double, 1 << kMaxTerms> shift_{};  ///< sum_S a_i per subset
  std::array<double, 1 << kMaxTerms> sign_{};   ///< (-1)^|S|
};

}  // namespace ipwalk::detail
