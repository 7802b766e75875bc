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

/// y_j = A(:,j) . x for the three columns of nodes [n0, n1): one pass over the
/// node's row blocks (rows of column 3n, stride 3) serves the three columns.
/// Each sum runs over the column's rows in order (deterministic).
void gather_nodes(const SparseMatrix& a, const double* x, double* y, Eigen::Index n0,
                  Eigen::Index n1) {
  const int* outer = a.outerIndexPtr();
  const int* inner = a.innerIndexPtr();
  const double* val = a.valuePtr();
  for (Eigen::Index n = n0; n < n1; ++n) {
    const int b0 = outer[3 * n];
    const int len = outer[3 * n + 1] - b0;
    const int* r = inner + b0;
    for (int c = 0; c < 3; ++c) {
      // Six partial sums (two row blocks in flight): the add latency, not the
      // memory, bounded the three-sum loop (1.55 vs Eigen's 1.38 ms per
      // product of the reference mass matrix, 1 thread).
      const double* v = val + b0 + c * len;
      double s0 = 0.0, s1 = 0.0, s2 = 0.0, t0 = 0.0, t1 = 0.0, t2 = 0.0;
      int k = 0;
      for (; k + 6 <= len; k += 6) {
        const double* xa = x + r[k];
        const double* xb = x + r[k + 3];
        s0 += v[k] * xa[0];
        s1 += v[k + 1] * xa[1];
        s2 += v[k + 2] * xa[2];
        t0 += v[k + 3] * xb[0];
        t1 += v[k + 4] * xb[1];
        t2 += v[k + 5] * xb[2];
      }
      if (k < len) {
        const double* xa = x + r[k];
        s0 += v[k] * xa[0];
        s1 += v[k + 1] * xa[1];
        s2 += v[k + 2] * xa[2];
      }
      y[3 * n + c] = ((s0 + t0) + (s1 + t1)) + (s2 + t2);
    }
  }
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

SymmetricProduct::SymmetricProduct(const SparseMatrix& a)
    : a_(&a), gather_(is_exactly_symmetric(a)) {}

void SymmetricProduct::apply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const {
  if (!a_) throw std::logic_error("SymmetricProduct::apply: no matrix bound");
  const SparseMatrix& a = *a_;
  if (x.size() != a.cols())
    throw std::invalid_argument(fmt::format(
        "SymmetricProduct::apply: x has {} entries, the matrix {} columns", x.size(), a.cols()));
  const Eigen::Index nnz = a.nonZeros();
  // One thread: Eigen's scatter product is ~15 % faster than the gather.
  if (!gather_ || nnz < kParallelNonzeros || omp_in_parallel() || omp_get_max_threads() < 2) {
    y.noalias() = a * x;
    return;
  }
  y.resize(a.rows());
  const Eigen::Index nn = a.cols() / 3;
  const int* outer = a.outerIndexPtr();
  const double* xp = x.data();
  double* yp = y.data();
#pragma omp parallel
  {
    // Node ranges of about equal nonzeros (the sums do not depend on them).
    const auto t = static_cast<Eigen::Index>(omp_get_thread_num());
    const auto nt = static_cast<Eigen::Index>(omp_get_num_threads());
    auto bound = [&](Eigen::Index part) {
      if (part >= nt) return nn;
      const Eigen::Index target = nnz * part / nt;
      Eigen::Index lo = 0, hi = nn;  // first node whose columns start at or after target
      while (lo < hi) {
        const Eigen::Index mid = (lo + hi) / 2;
        if (outer[3 * mid] < target)
          lo = mid + 1;
        else
          hi = mid;
      }
      return lo;
    };
    gather_nodes(a, xp, yp, bound(t), bound(t + 1));
  }
}

}  // namespace trackbed::continuum
