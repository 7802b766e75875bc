#include "trackbed/continuum/symmetric_product.hpp"

#include <fmt/format.h>

#include <omp.h>

#include <algorithm>
#include <stdexcept>

namespace trackbed::continuum {
namespace {

/// Below this many nonzeros the product runs on the calling thread (a parallel
/// region costs more than the product of a small test mesh).
constexpr Eigen::Index kParallelNonzeros = 30000;

/// The two parts of the half-stored product (fixed: the sums, and so the
/// bits, do not depend on the thread count).
constexpr int kParts = 2;

/// Column nodes [n0, n1) of the half-stored matrix (blocks B(m, n), m <= n,
/// nine values column-major each): y_n = sum_m B(m, n)^T x_m over the stored
/// blocks in row order (written, not added: the column's first touch of y_n
/// comes before any scatter into it, scatters go to rows m < n), and the
/// scatter y_m += B(m, n) x_n for m < n: into y for m >= n0 (already written
/// by this part), into `cross` for m < n0 (another part's nodes).
void half_nodes(const double* v, const int* rows, const int* outer, const double* x, double* y,
                double* cross, Eigen::Index n0, Eigen::Index n1) {
  const Eigen::Index lo = 3 * n0;
  for (Eigen::Index n = n0; n < n1; ++n) {
    const double xn0 = x[3 * n], xn1 = x[3 * n + 1], xn2 = x[3 * n + 2];
    double g0 = 0.0, g1 = 0.0, g2 = 0.0;
    const int b1 = outer[n + 1];
    for (int k = outer[n]; k < b1; ++k) {
      const double* b = v + 9 * static_cast<std::ptrdiff_t>(k);
      const int r = rows[k];
      const double* xm = x + r;
      const double xm0 = xm[0], xm1 = xm[1], xm2 = xm[2];
      g0 += b[0] * xm0 + b[1] * xm1 + b[2] * xm2;
      g1 += b[3] * xm0 + b[4] * xm1 + b[5] * xm2;
      g2 += b[6] * xm0 + b[7] * xm1 + b[8] * xm2;
      if (r == 3 * n) continue;  // the diagonal block (the column's last)
      double* ym = r >= lo ? y + r : cross + r;
      ym[0] += b[0] * xn0 + b[3] * xn1 + b[6] * xn2;
      ym[1] += b[1] * xn0 + b[4] * xn1 + b[7] * xn2;
      ym[2] += b[2] * xn0 + b[5] * xn1 + b[8] * xn2;
    }
    y[3 * n] = g0;
    y[3 * n + 1] = g1;
    y[3 * n + 2] = g2;
  }
}

/// y = (m (x) I_3) x for nodes [n0, n1) from the copy of m: each y_i summed
/// over the node's row blocks in order, even blocks into s, odd ones into t
/// (two chains for the add latency), y = s + t.
void scalar_nodes(const double* m, const int* rows, const int* outer, const double* x, double* y,
                  Eigen::Index n0, Eigen::Index n1) {
  for (Eigen::Index n = n0; n < n1; ++n) {
    const int b0 = outer[n], b1 = outer[n + 1];
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, t0 = 0.0, t1 = 0.0, t2 = 0.0;
    int k = b0;
    for (; k + 2 <= b1; k += 2) {
      const double* xa = x + rows[k];
      const double* xb = x + rows[k + 1];
      const double va = m[k], vb = m[k + 1];
      s0 += va * xa[0];
      s1 += va * xa[1];
      s2 += va * xa[2];
      t0 += vb * xb[0];
      t1 += vb * xb[1];
      t2 += vb * xb[2];
    }
    if (k < b1) {
      const double* xa = x + rows[k];
      s0 += m[k] * xa[0];
      s1 += m[k] * xa[1];
      s2 += m[k] * xa[2];
    }
    y[3 * n] = s0 + t0;
    y[3 * n + 1] = s1 + t1;
    y[3 * n + 2] = s2 + t2;
  }
}

/// First node n whose entries start at or after `target` (outer[stride n] >=
/// target; stride 3 for a matrix's column starts, 1 for the scalar copy's).
Eigen::Index first_node_at(const int* outer, Eigen::Index stride, Eigen::Index nn,
                           Eigen::Index target) {
  Eigen::Index lo = 0, hi = nn;
  while (lo < hi) {
    const Eigen::Index mid = (lo + hi) / 2;
    if (outer[stride * mid] < target)
      lo = mid + 1;
    else
      hi = mid;
  }
  return lo;
}

}  // namespace

bool is_node_blocked(const SparseMatrix& a) {
  if (!a.isCompressed() || a.rows() != a.cols() || a.cols() % 3 != 0) return false;
  const int* outer = a.outerIndexPtr();
  const int* inner = a.innerIndexPtr();
  const Eigen::Index nn = a.cols() / 3;
  for (Eigen::Index n = 0; n < nn; ++n) {
    const int b0 = outer[3 * n], b1 = outer[3 * n + 1], b2 = outer[3 * n + 2],
              b3 = outer[3 * n + 3];
    const int len = b1 - b0;
    if (len % 3 != 0 || b2 - b1 != len || b3 - b2 != len) return false;
    for (int k = 0; k < len; ++k) {
      const int r = inner[b0 + k];
      if (inner[b1 + k] != r || inner[b2 + k] != r) return false;
      if (k % 3 == 0 ? r % 3 != 0 : r != inner[b0 + k - 1] + 1) return false;
    }
  }
  return true;
}

bool is_exactly_symmetric(const SparseMatrix& a) {
  if (!is_node_blocked(a)) return false;
  const int* outer = a.outerIndexPtr();
  const int* inner = a.innerIndexPtr();
  const double* val = a.valuePtr();
  const Eigen::Index nn = a.cols() / 3;
  for (Eigen::Index n = 0; n < nn; ++n) {
    const int b0 = outer[3 * n];
    const int len = outer[3 * n + 1] - b0;
    for (int k = 0; k < len; k += 3) {
      // Block (m, n) against block (n, m): find 3n among node m's rows.
      const int m = inner[b0 + k] / 3;
      const int c0 = outer[3 * m];
      const int* first = inner + c0;
      const int* last = inner + outer[3 * m + 1];
      const int* pos = std::lower_bound(first, last, static_cast<int>(3 * n));
      if (pos == last || *pos != 3 * n) return false;
      const auto kt = static_cast<int>(pos - first);
      for (int c = 0; c < 3; ++c)      // column 3n + c
        for (int r = 0; r < 3; ++r) {  // row 3m + r
          const double aij = val[outer[3 * n + c] + k + r];
          const double aji = val[outer[3 * m + r] + kt + c];
          if (!(aij == aji)) return false;
        }
    }
  }
  return true;
}

bool has_scalar_blocks(const SparseMatrix& a) {
  if (!is_node_blocked(a)) return false;
  const int* outer = a.outerIndexPtr();
  const double* val = a.valuePtr();
  const Eigen::Index nn = a.cols() / 3;
  for (Eigen::Index n = 0; n < nn; ++n) {
    const int b0 = outer[3 * n];
    const int len = outer[3 * n + 1] - b0;
    for (int k = 0; k < len; k += 3) {
      const double d = val[b0 + k];
      for (int c = 0; c < 3; ++c)
        for (int r = 0; r < 3; ++r) {
          const double v = val[b0 + c * len + k + r];
          if (r == c ? !(v == d) : !(v == 0.0)) return false;
        }
    }
  }
  return true;
}

SymmetricProduct::SymmetricProduct(const SparseMatrix& a)
    : a_(&a), gather_(is_exactly_symmetric(a)) {
  if (!gather_) return;
  const int* outer = a.outerIndexPtr();
  const int* inner = a.innerIndexPtr();
  const double* val = a.valuePtr();
  const Eigen::Index nn = a.cols() / 3;
  if (has_scalar_blocks(a)) {
    scalar_outer_.resize(static_cast<std::size_t>(nn) + 1);
    scalar_values_.reserve(static_cast<std::size_t>(a.nonZeros() / 9));
    scalar_rows_.reserve(static_cast<std::size_t>(a.nonZeros() / 9));
    for (Eigen::Index n = 0; n < nn; ++n) {
      scalar_outer_[static_cast<std::size_t>(n)] = static_cast<int>(scalar_values_.size());
      const int b0 = outer[3 * n];
      const int len = outer[3 * n + 1] - b0;
      for (int k = 0; k < len; k += 3) {
        scalar_values_.push_back(val[b0 + k]);
        scalar_rows_.push_back(inner[b0 + k]);
      }
    }
    scalar_outer_[static_cast<std::size_t>(nn)] = static_cast<int>(scalar_values_.size());
    if (!scalar_values_.empty()) return;
    scalar_outer_.clear();  // an all-empty matrix: the half-stored path
  }
  // The blocks B(m, n) = A(3m.., 3n..) with m <= n, column-major.
  half_outer_.resize(static_cast<std::size_t>(nn) + 1);
  half_values_.reserve(static_cast<std::size_t>(a.nonZeros() / 2 + 9 * nn));
  half_rows_.reserve(static_cast<std::size_t>(a.nonZeros() / 18 + nn));
  for (Eigen::Index n = 0; n < nn; ++n) {
    half_outer_[static_cast<std::size_t>(n)] = static_cast<int>(half_rows_.size());
    const int b0 = outer[3 * n];
    const int len = outer[3 * n + 1] - b0;
    for (int k = 0; k < len; k += 3) {
      const int r = inner[b0 + k];
      if (r > 3 * n) break;  // rows ascend
      half_rows_.push_back(r);
      for (int c = 0; c < 3; ++c)
        for (int i = 0; i < 3; ++i) half_values_.push_back(val[b0 + c * len + k + i]);
    }
  }
  half_outer_[static_cast<std::size_t>(nn)] = static_cast<int>(half_rows_.size());
  // Part boundaries: about equal stored blocks.
  split_.assign(kParts + 1, 0);
  const auto blocks = static_cast<Eigen::Index>(half_rows_.size());
  for (int p = 1; p < kParts; ++p)
    split_[static_cast<std::size_t>(p)] =
        first_node_at(half_outer_.data(), 1, nn, blocks * p / kParts);
  split_[kParts] = nn;
  cross_.assign(static_cast<std::size_t>(3 * split_[kParts - 1]), 0.0);
}

void SymmetricProduct::apply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const {
  if (!a_) throw std::logic_error("SymmetricProduct::apply: no matrix bound");
  const SparseMatrix& a = *a_;
  if (x.size() != a.cols())
    throw std::invalid_argument(fmt::format(
        "SymmetricProduct::apply: x has {} entries, the matrix {} columns", x.size(), a.cols()));
  if (!gather_) {
    y.noalias() = a * x;
    return;
  }
  const bool parallel =
      a.nonZeros() >= kParallelNonzeros && !omp_in_parallel() && omp_get_max_threads() >= 2;
  y.resize(a.rows());
  const Eigen::Index nn = a.cols() / 3;
  const double* xp = x.data();
  double* yp = y.data();
  if (!scalar_values_.empty()) {
    // A = m (x) I_3: the copy of m (a ninth of the values).
    const double* m = scalar_values_.data();
    const int* rows = scalar_rows_.data();
    const int* souter = scalar_outer_.data();
    if (!parallel) {
      scalar_nodes(m, rows, souter, xp, yp, 0, nn);
      return;
    }
    const auto blocks = static_cast<Eigen::Index>(scalar_values_.size());
#pragma omp parallel
    {
      // Node ranges of about equal blocks (the sums do not depend on them).
      const auto t = static_cast<Eigen::Index>(omp_get_thread_num());
      const auto nt = static_cast<Eigen::Index>(omp_get_num_threads());
      auto bound = [&](Eigen::Index part) {
        return part >= nt ? nn : first_node_at(souter, 1, nn, blocks * part / nt);
      };
      scalar_nodes(m, rows, souter, xp, yp, bound(t), bound(t + 1));
    }
    return;
  }
  // Half-stored: kParts fixed parts of the column nodes; part p > 0 scatters
  // into the rows of the parts before it through cross_, added at the end in
  // part order. One thread runs the parts one after the other (same sums).
  const double* v = half_values_.data();
  const int* rows = half_rows_.data();
  const int* houter = half_outer_.data();
  double* cross = cross_.data();
  const auto cross_size = static_cast<Eigen::Index>(cross_.size());
  auto run_part = [&](int p) {
    const Eigen::Index n0 = split_[static_cast<std::size_t>(p)];
    const Eigen::Index n1 = split_[static_cast<std::size_t>(p) + 1];
    if (p > 0) std::fill(cross, cross + 3 * n0, 0.0);
    half_nodes(v, rows, houter, xp, yp, cross, n0, n1);
  };
  static_assert(kParts == 2, "cross_ holds one later part's scatters");
  if (!parallel) {
    run_part(0);
    run_part(1);
  } else {
#pragma omp parallel num_threads(kParts)
    {
      const int t = omp_get_thread_num();
      if (omp_get_num_threads() == kParts) {
        run_part(t);
      } else if (t == 0) {
        run_part(0);
        run_part(1);
      }
    }
  }
  for (Eigen::Index i = 0; i < cross_size; ++i) yp[i] += cross[i];
}

}  // namespace trackbed::continuum
