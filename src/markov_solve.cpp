// Solving the interval Markov chain (markov.hpp): interval iteration for the
// finite horizon, policy iteration with UMFPACK checked as a sub- or
// super-solution for expected steps, and the point chain.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <utility>

#include <Eigen/UmfPackSupport>

#include "ipwalk/detail/markov_chain.hpp"

namespace ipwalk::detail {
namespace {

using R = OutwardRounding;
using Sparse = Eigen::SparseMatrix<double>;
constexpr double kInf = std::numeric_limits<double>::infinity();

/// Range minima or maxima of a vector in O(1) per query (sparse table, its
/// levels stored flat with stride n so that a query is two loads).
class RangeExtreme {
 public:
  /// The two table cells whose extreme is that of v[lo..hi].
  struct Query {
    std::uint32_t a, b;
  };
  RangeExtreme(std::size_t n, Sense sense) : n_(n), sense_(sense) {
    std::size_t levels = 1;
    while ((std::size_t{2} << (levels - 1)) <= n) ++levels;
    cells_.resize(levels * n);
  }
  RangeExtreme(const std::vector<double>& v, Sense sense) : RangeExtreme(v.size(), sense) { rebuild(v); }
  /// Refills the table from v (of the size given at construction).
  void rebuild(const std::vector<double>& v) {
    std::copy(v.begin(), v.end(), cells_.begin());
    std::size_t k = 0;
    for (std::size_t w = 1; 2 * w <= n_; w *= 2, ++k) {
      const double* prev = cells_.data() + k * n_;
      double* next = cells_.data() + (k + 1) * n_;
      for (std::size_t i = 0; i + 2 * w <= n_; ++i) next[i] = pick(prev[i], prev[i + w]);
    }
  }
  Query query(int lo, int hi) const {
    const auto len = static_cast<unsigned>(hi - lo + 1);
    const auto k = static_cast<std::uint32_t>(31 - __builtin_clz(len));
    return {static_cast<std::uint32_t>(k * n_ + static_cast<std::size_t>(lo)),
            static_cast<std::uint32_t>(k * n_ + static_cast<std::size_t>(hi) + 1 - (std::size_t{1} << k))};
  }
  double operator()(Query q) const { return pick(cells_[q.a], cells_[q.b]); }
  double operator()(int lo, int hi) const { return (*this)(query(lo, hi)); }

 private:
  double pick(double a, double b) const { return sense_ == Sense::min ? std::min(a, b) : std::max(a, b); }
  std::size_t n_;
  Sense sense_;
  std::vector<double> cells_;
};

/// One application of the Bellman operator to row `r` (without the step's
/// own count), rounded outward: min rounds down and gives the deficit to
/// nothing (values >= 0), max rounds up and gives it to the worst item. The
/// sum of n nonnegative products in round-to-nearest is within a relative
/// (n + 1) u / (1 - (n + 1) u) of the exact one (Higham, Accuracy and
/// Stability, eq. 3.5), plus at most u_min / 2 per product that underflows:
/// one widening at the end instead of two per term. `term(j)` is item j's
/// mass and the extreme of the values it may reach.
template <class Term>
double apply_row(const ChainRow& r, const Term& term, Sense sense) {
  double acc = 0.0, worst = 0.0;
  int terms = 0;
  for (std::size_t j = 0; j < r.items.size(); ++j) {
    const auto [mass, v] = term(j);
    if (v == 0.0) continue;  // an exact zero term (keeps a proved 0 exactly 0)
    if (sense == Sense::max && v == kInf) return kInf;
    acc += mass * v;
    worst = std::max(worst, v);
    ++terms;
  }
  if (sense == Sense::max && r.deficit > 0.0 && worst > 0.0) {
    acc += r.deficit * worst;
    ++terms;
  }
  if (terms == 0) return 0.0;
  const double relative = (2.0 * terms + 4.0) * 0x1p-53;
  const double underflow = terms * std::numeric_limits<double>::denorm_min();
  return sense == Sense::min ? std::max(0.0, R::down(acc * (1.0 - relative) - underflow))
                             : R::up(acc * (1.0 + relative) + underflow);
}

double apply_row(const ChainRow& r, const RangeExtreme& ext, Sense sense) {
  return apply_row(r, [&](std::size_t j) { return std::pair{r.items[j].mass, ext(r.items[j].lo, r.items[j].hi)}; }, sense);
}

std::vector<char> bool_mask(std::size_t n) { return std::vector<char>(n, 0); }

/// Prefix counts of a mask: any member in [lo, hi] in O(1).
struct Prefix {
  std::vector<int> sum;
  explicit Prefix(const std::vector<char>& mask) : sum(mask.size() + 1, 0) {
    for (std::size_t i = 0; i < mask.size(); ++i) sum[i + 1] = sum[i] + (mask[i] ? 1 : 0);
  }
  bool any(int lo, int hi) const { return sum[static_cast<std::size_t>(hi) + 1] > sum[static_cast<std::size_t>(lo)]; }
};

/// Reverse edges: for each state, the bins with an item that may go there.
std::vector<std::vector<int>> predecessors(const std::vector<ChainRow>& rows, std::size_t states) {
  std::vector<std::vector<int>> pred(states);
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (const ChainItem& it : rows[i].items)
      for (int j = it.lo; j <= it.hi; ++j)
        if (pred[static_cast<std::size_t>(j)].empty() || pred[static_cast<std::size_t>(j)].back() != static_cast<int>(i))
          pred[static_cast<std::size_t>(j)].push_back(static_cast<int>(i));
  return pred;
}

/// States (bins) from which `from` can be reached with positive probability
/// under some choice, restricted to bins with allowed[i] (from included).
std::vector<char> can_reach(const std::vector<std::vector<int>>& pred, const std::vector<char>& from,
                            const std::vector<char>& allowed) {
  std::vector<char> seen = from;
  std::deque<int> queue;
  for (std::size_t s = 0; s < from.size(); ++s)
    if (from[s]) queue.push_back(static_cast<int>(s));
  while (!queue.empty()) {
    const int s = queue.front();
    queue.pop_front();
    for (int i : pred[static_cast<std::size_t>(s)]) {
      if (seen[static_cast<std::size_t>(i)] || !allowed[static_cast<std::size_t>(i)]) continue;
      seen[static_cast<std::size_t>(i)] = 1;
      queue.push_back(i);
    }
  }
  return seen;
}

/// Bins with finite extreme expected steps. min: some policy absorbs almost
/// surely (P_max(reach) = 1: iterated reachability within the bins all of
/// whose items can stay). max: no policy avoids absorption with positive
/// probability (cannot reach the bins that can avoid it for ever, or an
/// absorbing state of infinite value).
std::vector<char> finite_bins(const std::vector<ChainRow>& rows, const Absorbing& a, Sense sense,
                              const std::vector<std::vector<int>>& pred) {
  const std::size_t n = rows.size(), states = a.absorbing.size();
  std::vector<char> target = bool_mask(states), all = bool_mask(states);
  for (std::size_t s = 0; s < states; ++s) {
    target[s] = a.absorbing[s] && a.value[s] < kInf;
    all[s] = s < n && !a.absorbing[s];
  }
  if (sense == Sense::min) {
    std::vector<char> u = all;
    for (;;) {
      std::vector<char> stay = u;
      for (std::size_t s = 0; s < states; ++s) stay[s] = stay[s] || target[s];
      const Prefix p(stay);
      std::vector<char> ok = bool_mask(states);
      for (std::size_t i = 0; i < n; ++i) {
        if (!u[i]) continue;
        ok[i] = 1;
        for (const ChainItem& it : rows[i].items) ok[i] = ok[i] && p.any(it.lo, it.hi);
      }
      std::vector<char> reach = can_reach(pred, target, ok);
      for (std::size_t s = 0; s < states; ++s) reach[s] = reach[s] && u[s];
      if (reach == u) return u;
      u = reach;
    }
  }
  // max: the bins that can avoid the target for ever (greatest fixpoint).
  std::vector<char> z = all;
  for (std::size_t s = 0; s < states; ++s) z[s] = z[s] || (a.absorbing[s] && a.value[s] == kInf);
  for (bool changed = true; changed;) {
    changed = false;
    const Prefix p(z);
    for (std::size_t i = 0; i < n; ++i) {
      if (!z[i] || a.absorbing[i]) continue;
      for (const ChainItem& it : rows[i].items)
        if (!p.any(it.lo, it.hi)) {
          z[i] = 0;
          changed = true;
          break;
        }
    }
  }
  const std::vector<char> bad = can_reach(pred, z, all);
  std::vector<char> finite = all;
  for (std::size_t s = 0; s < states; ++s) finite[s] = all[s] && !bad[s];
  return finite;
}

/// Solves t = 1 + Q t on the bins of `index` (>= 0) for the chosen states
/// of each item, absorbing values added; UMFPACK.
std::optional<std::vector<double>> solve_policy(const std::vector<ChainRow>& rows, const Absorbing& a,
                                                const std::vector<std::vector<int>>& choice,
                                                const std::vector<int>& index, int size) {
  std::vector<Eigen::Triplet<double>> t;
  Eigen::VectorXd b(size);
  b.setOnes();
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (index[i] < 0) continue;
    t.emplace_back(index[i], index[i], 1.0);
    for (std::size_t k = 0; k < rows[i].items.size(); ++k) {
      const int j = choice[i][k];
      const double m = rows[i].items[k].mass;
      if (a.absorbing[static_cast<std::size_t>(j)]) b[index[i]] += m * a.value[static_cast<std::size_t>(j)];
      else t.emplace_back(index[i], index[static_cast<std::size_t>(j)], -m);
    }
  }
  Sparse m(size, size);
  m.setFromTriplets(t.begin(), t.end());
  Eigen::UmfPackLU<Sparse> lu;
  lu.compute(m);
  if (lu.info() != Eigen::Success) return std::nullopt;
  const Eigen::VectorXd x = lu.solve(b);
  if (lu.info() != Eigen::Success || !x.allFinite()) return std::nullopt;
  return std::vector<double>(x.data(), x.data() + size);
}

/// Best choice per item for the value vector v: the first allowed state of
/// the item's range with its extreme value, where that beats the current
/// choice by more than a relative 1e-15 (else the current one stays). The
/// tolerance must stay far below one step over the values: expected steps
/// of 1e12 with a 1e-12 one left the policy a step from optimal, and its
/// value failed the sub-solution check by that step. Range extremes over v
/// with the states not allowed masked out: O(1) per item.
bool improve(const std::vector<ChainRow>& rows, const std::vector<double>& v, const std::vector<char>& allowed,
             Sense sense, std::vector<std::vector<int>>& choice) {
  std::vector<double> masked(v.size());
  for (std::size_t s = 0; s < v.size(); ++s) masked[s] = allowed[s] ? v[s] : sense == Sense::min ? kInf : -kInf;
  const RangeExtreme ext(masked, sense);
  bool changed = false;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    for (std::size_t k = 0; k < choice[i].size(); ++k) {
      const ChainItem& it = rows[i].items[k];
      const double best = ext(it.lo, it.hi), now = v[static_cast<std::size_t>(choice[i][k])];
      if (!(sense == Sense::min ? best < now * (1 - 1e-15) : best > now * (1 + 1e-15) + 1e-300)) continue;
      for (int j = it.lo; j <= it.hi; ++j)
        if (allowed[static_cast<std::size_t>(j)] && v[static_cast<std::size_t>(j)] == best) {
          choice[i][k] = j;
          changed = true;
          break;
        }
    }
  }
  return changed;
}

/// An initial proper policy for min: per item, the allowed state nearest to
/// the target (BFS layers over the reverse edges).
std::vector<std::vector<int>> initial_policy(const std::vector<ChainRow>& rows, const Absorbing& a,
                                             const std::vector<char>& allowed,
                                             const std::vector<std::vector<int>>& pred) {
  std::vector<int> dist(a.absorbing.size(), std::numeric_limits<int>::max());
  std::deque<int> queue;
  for (std::size_t s = 0; s < a.absorbing.size(); ++s)
    if (a.absorbing[s] && a.value[s] < kInf) {
      dist[s] = 0;
      queue.push_back(static_cast<int>(s));
    }
  while (!queue.empty()) {
    const int s = queue.front();
    queue.pop_front();
    for (int i : pred[static_cast<std::size_t>(s)])
      if (allowed[static_cast<std::size_t>(i)] && dist[static_cast<std::size_t>(i)] == std::numeric_limits<int>::max()) {
        dist[static_cast<std::size_t>(i)] = dist[static_cast<std::size_t>(s)] + 1;
        queue.push_back(i);
      }
  }
  std::vector<std::vector<int>> choice(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (const ChainItem& it : rows[i].items) {
      int best = it.lo;
      for (int j = it.lo; j <= it.hi; ++j)
        if (allowed[static_cast<std::size_t>(j)] &&
            (!allowed[static_cast<std::size_t>(best)] || dist[static_cast<std::size_t>(j)] < dist[static_cast<std::size_t>(best)]))
          best = j;
      choice[i].push_back(best);
    }
  return choice;
}

/// True if v is a sub-solution (min: v <= 1 + B v) or super-solution (max:
/// v >= 1 + B v) on the finite bins, in outward-rounded arithmetic.
bool certifies(const std::vector<ChainRow>& rows, const std::vector<double>& v, const std::vector<char>& finite,
               Sense sense) {
  const RangeExtreme ext(v, sense);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (!finite[i]) continue;
    const double b = apply_row(rows[i], ext, sense);
    if (sense == Sense::min ? !(v[i] <= R::down(1.0 + b)) : !(v[i] >= R::up(1.0 + b))) return false;
  }
  return true;
}

}  // namespace

std::vector<double> iterate_horizon(const std::vector<ChainRow>& rows, const Absorbing& a, Sense sense, int steps) {
  std::vector<double> v(a.absorbing.size(), 0.0);
  for (std::size_t s = 0; s < v.size(); ++s)
    if (a.absorbing[s]) v[s] = a.value[s];
  // A bin k item-steps away from every absorbing state of nonzero value
  // keeps the value 0 (exactly) for its first k rounds: rows are applied
  // from the round their distance allows (never where it is infinite).
  const std::vector<std::vector<int>> pred = predecessors(rows, v.size());
  std::vector<int> distance(v.size(), std::numeric_limits<int>::max());
  std::deque<int> queue;
  for (std::size_t s = 0; s < v.size(); ++s)
    if (a.absorbing[s] && v[s] != 0.0) {
      distance[s] = 0;
      queue.push_back(static_cast<int>(s));
    }
  while (!queue.empty()) {
    const auto s = static_cast<std::size_t>(queue.front());
    queue.pop_front();
    for (int i : pred[s])
      if (distance[static_cast<std::size_t>(i)] == std::numeric_limits<int>::max()) {
        distance[static_cast<std::size_t>(i)] = distance[s] + 1;
        queue.push_back(i);
      }
  }
  std::vector<std::size_t> order;  // the bins to apply, nearest first
  for (std::size_t i = 0; i < rows.size(); ++i)
    if (!a.absorbing[i] && distance[i] != std::numeric_limits<int>::max()) order.push_back(i);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t x, std::size_t y) { return distance[x] < distance[y]; });
  // The round map is a fixed function of v once every row is applied, so
  // a round that changes nothing (bitwise) is a fixed point: every later
  // round returns the same vector, and the loop may stop there.
  const int all_applied = order.empty() ? 0 : distance[order.back()] - 1;
  // Once all are applied, the rows in index order (one pass over memory).
  std::vector<std::size_t> by_index = order;
  std::sort(by_index.begin(), by_index.end());
  // Each item's mass and table cells, packed: only the table changes per round.
  struct Term {
    double mass;
    RangeExtreme::Query cells;
  };
  RangeExtreme ext(v.size(), sense);
  std::vector<std::size_t> first(rows.size() + 1, 0);
  for (std::size_t i = 0; i < rows.size(); ++i) first[i + 1] = first[i] + rows[i].items.size();
  std::vector<Term> packed(first.back());
  for (std::size_t i = 0; i < rows.size(); ++i)
    for (std::size_t j = 0; j < rows[i].items.size(); ++j) {
      const ChainItem& it = rows[i].items[j];
      packed[first[i] + j] = {it.mass, ext.query(it.lo, it.hi)};
    }
  std::vector<double> next = v;
  for (int k = 0; k < steps; ++k) {
    ext.rebuild(v);
    for (std::size_t i : k >= all_applied ? by_index : order) {
      if (distance[i] > k + 1) break;
      const Term* row = packed.data() + first[i];
      next[i] = std::clamp(apply_row(rows[i], [&](std::size_t j) { return std::pair{row[j].mass, ext(row[j].cells)}; }, sense),
                           0.0, 1.0);
    }
    std::swap(v, next);
    if (k >= all_applied && v == next) break;
  }
  v.resize(rows.size());
  return v;
}

std::vector<double> expected_steps(const std::vector<ChainRow>& rows, const Absorbing& a, Sense sense) {
  const std::size_t n = rows.size(), states = a.absorbing.size();
  const auto pred = predecessors(rows, states);
  const std::vector<char> finite = finite_bins(rows, a, sense, pred);
  std::vector<char> allowed = finite;  // the states a finite bin's policy may choose
  for (std::size_t s = 0; s < states; ++s) allowed[s] = allowed[s] || (a.absorbing[s] && a.value[s] < kInf);
  std::vector<int> index(n, -1);
  int size = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (finite[i]) index[i] = size++;
  std::vector<double> v(states, kInf);
  for (std::size_t s = 0; s < states; ++s)
    if (a.absorbing[s]) v[s] = a.value[s];
  std::vector<std::vector<int>> choice = initial_policy(rows, a, allowed, pred);
  std::optional<std::vector<double>> best;
  for (int round = 0; round < 40 && size > 0; ++round) {
    const auto t = solve_policy(rows, a, choice, index, size);
    if (!t) break;
    best = t;
    for (std::size_t i = 0; i < n; ++i)
      if (index[i] >= 0) v[i] = (*t)[static_cast<std::size_t>(index[i])];
    if (!improve(rows, v, allowed, sense, choice)) break;
  }
  // Check the candidate; shrink (min) or inflate (max) it until it holds.
  // Since t - Q t = 1 for the policy's value t, shrinking by a factor
  // (1 - s) leaves a margin of s steps per row: it must outweigh the check's
  // outward rounding, a relative ~1e-14 of the values (0.02 steps at 1e12),
  // hence the fine steps between 1e-2 and 0.1.
  std::vector<double> proved(states, kInf);
  for (std::size_t s = 0; s < states; ++s)
    if (a.absorbing[s]) proved[s] = a.value[s];
  bool ok = false;
  if (best) {
    for (double slack : {1e-9, 1e-6, 1e-4, 1e-3, 1e-2, 2e-2, 4e-2, 7e-2, 0.1, 0.2, 0.5, 0.9, 0.99}) {
      std::vector<double> c = proved;
      for (std::size_t i = 0; i < n; ++i)
        if (index[i] >= 0) {
          const double x = (*best)[static_cast<std::size_t>(index[i])];
          c[i] = sense == Sense::min ? std::max(1.0, x * (1 - slack)) : x * (1 + slack) + slack;
        }
      if (certifies(rows, c, finite, sense)) {
        proved = c;
        ok = true;
        break;
      }
    }
  }
  if (!ok && sense == Sense::min)  // every bin takes at least one step: a sub-solution
    for (std::size_t i = 0; i < n; ++i)
      if (finite[i]) proved[i] = 1.0;
  proved.resize(n);
  return proved;
}

std::vector<double> expected_steps_point(const Eigen::SparseMatrix<double, Eigen::RowMajor>& p,
                                         const std::vector<char>& absorbing) {
  const auto n = static_cast<std::size_t>(p.rows()), states = static_cast<std::size_t>(p.cols());
  std::vector<std::vector<int>> pred(states);
  for (int i = 0; i < p.outerSize(); ++i)
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(p, i); it; ++it)
      if (it.value() > 0) pred[static_cast<std::size_t>(it.col())].push_back(i);
  std::vector<char> target = bool_mask(states), all = bool_mask(states);
  for (std::size_t s = 0; s < states; ++s) {
    target[s] = s >= n || absorbing[s];
    all[s] = !target[s];
  }
  const std::vector<char> reach = can_reach(pred, target, all);
  std::vector<char> stuck = bool_mask(states);
  for (std::size_t s = 0; s < n; ++s) stuck[s] = !reach[s];
  const std::vector<char> bad = can_reach(pred, stuck, all);
  std::vector<int> index(n, -1);
  int size = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (all[i] && !bad[i]) index[i] = size++;
  std::vector<double> out(n, kInf);
  for (std::size_t i = 0; i < n; ++i)
    if (target[i]) out[i] = 0.0;
  if (size == 0) return out;
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < p.outerSize(); ++i) {
    if (index[static_cast<std::size_t>(i)] < 0) continue;
    t.emplace_back(index[static_cast<std::size_t>(i)], index[static_cast<std::size_t>(i)], 1.0);
    for (Eigen::SparseMatrix<double, Eigen::RowMajor>::InnerIterator it(p, i); it; ++it)
      if (static_cast<std::size_t>(it.col()) < n && index[static_cast<std::size_t>(it.col())] >= 0)
        t.emplace_back(index[static_cast<std::size_t>(i)], index[static_cast<std::size_t>(it.col())], -it.value());
  }
  Sparse m(size, size);
  m.setFromTriplets(t.begin(), t.end());
  Eigen::UmfPackLU<Sparse> lu;
  lu.compute(m);
  if (lu.info() != Eigen::Success) return out;
  Eigen::VectorXd ones(size);
  ones.setOnes();
  const Eigen::VectorXd x = lu.solve(ones);
  for (std::size_t i = 0; i < n; ++i)
    if (index[i] >= 0) out[i] = x[index[i]];
  return out;
}

std::vector<double> horizon_point(const Eigen::SparseMatrix<double, Eigen::RowMajor>& p,
                                  const std::vector<double>& target_value, int steps) {
  const auto n = p.rows();
  Eigen::VectorXd v = Eigen::Map<const Eigen::VectorXd>(target_value.data(), p.cols());
  v.head(n).setZero();
  for (int k = 0; k < steps; ++k) {
    const Eigen::VectorXd next = p * v;
    v.head(n) = next;
  }
  return std::vector<double>(v.data(), v.data() + n);
}

}  // namespace ipwalk::detail
