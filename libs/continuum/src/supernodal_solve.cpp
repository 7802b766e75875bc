#include "supernodal_solve.hpp"

#include <dlfcn.h>
#include <omp.h>

#include <algorithm>
#include <cstddef>

namespace trackbed::continuum::detail {
namespace {

// Dense kernels on one supernode (column-major blocks, leading dimension ld):
// the process's BLAS, the one CHOLMOD is linked with, found by dlsym (the
// library does not link BLAS itself): CHOLMOD's own kernels, which were about
// 25 % faster here than Eigen's SSE2 ones (reference factor, 1 thread). Called
// inside an active OpenMP parallel region, an OpenMP BLAS runs on the calling
// thread. Without BLAS symbols in the process the schedule is not used.
using Trsv = void (*)(const char*, const char*, const char*, const int*, const double*, const int*,
                      double*, const int*, std::size_t, std::size_t, std::size_t);
using Gemv = void (*)(const char*, const int*, const int*, const double*, const double*, const int*,
                      const double*, const int*, const double*, double*, const int*, std::size_t);
struct Blas {
  Trsv trsv = reinterpret_cast<Trsv>(dlsym(RTLD_DEFAULT, "dtrsv_"));
  Gemv gemv = reinterpret_cast<Gemv>(dlsym(RTLD_DEFAULT, "dgemv_"));
};
const Blas& blas() {
  static const Blas b;
  return b;
}

constexpr int kOne = 1;
constexpr double kMinusOne = -1.0, kUnit = 1.0;

/// x = L1^-1 x, L1 n x n lower triangular.
void trsv_lower(int n, const double* a, int ld, double* x) {
  blas().trsv("L", "N", "N", &n, a, &ld, x, &kOne, 1, 1, 1);
}

/// x = L1^-T x.
void trsv_lower_transposed(int n, const double* a, int ld, double* x) {
  blas().trsv("L", "T", "N", &n, a, &ld, x, &kOne, 1, 1, 1);
}

/// y -= A x, A m x n.
void gemv_subtract(int m, int n, const double* a, int ld, const double* x, double* y) {
  blas().gemv("N", &m, &n, &kMinusOne, a, &ld, x, &kOne, &kUnit, y, &kOne, 1);
}

/// x -= A^T y, A m x n.
void gemv_transposed_subtract(int m, int n, const double* a, int ld, const double* y, double* x) {
  blas().gemv("T", &m, &n, &kMinusOne, a, &ld, y, &kOne, &kUnit, x, &kOne, 1);
}

/// The arrays of a supernodal factor.
struct View {
  const int* super;
  const int* pi;
  const int* px;
  const int* rows;
  const double* x;
  explicit View(const cholmod_factor& l)
      : super(static_cast<const int*>(l.super)),
        pi(static_cast<const int*>(l.pi)),
        px(static_cast<const int*>(l.px)),
        rows(static_cast<const int*>(l.s)),
        x(static_cast<const double*>(l.x)) {}
};

}  // namespace

SupernodalSolve::SupernodalSolve(const cholmod_factor& l) {
  if (!l.is_super || !l.is_ll || l.xtype != CHOLMOD_REAL || l.itype != CHOLMOD_INT ||
      l.dtype != CHOLMOD_DOUBLE || l.nsuper < 3 || !l.super || !l.pi || !l.px || !l.s)
    return;
  if (!blas().trsv || !blas().gemv) return;  // resolved here, outside any parallel region
  const View v(l);
  n_ = l.n;
  nsuper_ = l.nsuper;
  const auto ns = static_cast<int>(nsuper_);
  std::vector<int> col_super(n_), parent(nsuper_, -1);
  std::vector<double> weight(nsuper_), subtree(nsuper_);
  for (int s = 0; s < ns; ++s)
    for (int j = v.super[s]; j < v.super[s + 1]; ++j) col_super[static_cast<std::size_t>(j)] = s;
  double total = 0.0;
  for (int s = 0; s < ns; ++s) {
    const int nscol = v.super[s + 1] - v.super[s], nsrow = v.pi[s + 1] - v.pi[s];
    if (nsrow > nscol) {
      const int p = col_super[static_cast<std::size_t>(v.rows[v.pi[s] + nscol])];
      if (p <= s) return;  // not a supernodal elimination tree (parent after child)
      parent[static_cast<std::size_t>(s)] = p;
    }
    max_rows_below_ = std::max(max_rows_below_, static_cast<std::size_t>(nsrow - nscol));
    // Entries streamed per substitution: the lower triangle and the rows below.
    weight[static_cast<std::size_t>(s)] =
        0.5 * nscol * (nscol + 1.0) + static_cast<double>(nsrow - nscol) * nscol;
    total += weight[static_cast<std::size_t>(s)];
  }
  subtree = weight;
  std::vector<std::vector<int>> children(nsuper_);
  std::vector<int> frontier;
  for (int s = 0; s < ns; ++s) {
    const int p = parent[static_cast<std::size_t>(s)];
    if (p >= 0) {
      subtree[static_cast<std::size_t>(p)] += subtree[static_cast<std::size_t>(s)];
      children[static_cast<std::size_t>(p)].push_back(s);
    } else {
      frontier.push_back(s);
    }
  }
  // Move the heaviest subtree roots into T while that lowers the estimate
  // T + max(group loads) (the groups dealt largest first to the lighter one).
  auto by_weight = [&](int a, int b) {
    const double wa = subtree[static_cast<std::size_t>(a)],
                 wb = subtree[static_cast<std::size_t>(b)];
    return wa != wb ? wa > wb : a < b;
  };
  std::vector<int> top, best_top, best_frontier;
  std::vector<std::uint8_t> best_group;
  double w_top = 0.0, best_cost = total;
  for (int expansion = 0; expansion < 256 && !frontier.empty(); ++expansion) {
    std::sort(frontier.begin(), frontier.end(), by_weight);
    if (frontier.size() >= 2) {
      double load[2] = {0.0, 0.0};
      std::vector<std::uint8_t> group(frontier.size());
      for (std::size_t k = 0; k < frontier.size(); ++k) {
        const int g = load[1] < load[0] ? 1 : 0;
        group[k] = static_cast<std::uint8_t>(g);
        load[g] += subtree[static_cast<std::size_t>(frontier[k])];
      }
      const double cost = w_top + std::max(load[0], load[1]);
      if (cost < best_cost && load[1] > 0.0) {
        best_cost = cost;
        best_top = top;
        best_frontier = frontier;
        best_group = group;
      }
    }
    const int h = frontier.front();
    frontier.erase(frontier.begin());
    top.push_back(h);
    w_top += weight[static_cast<std::size_t>(h)];
    if (w_top >= best_cost) break;
    for (const int c : children[static_cast<std::size_t>(h)]) frontier.push_back(c);
  }
  critical_fraction_ = best_cost / total;
  if (best_frontier.empty() || critical_fraction_ > 0.8) return;
  // Group membership of every supernode (2 = T).
  std::vector<std::uint8_t> owner(nsuper_, 3);
  for (const int s : best_top) owner[static_cast<std::size_t>(s)] = 2;
  for (std::size_t k = 0; k < best_frontier.size(); ++k) {
    std::vector<int> stack{best_frontier[k]};
    while (!stack.empty()) {
      const int s = stack.back();
      stack.pop_back();
      owner[static_cast<std::size_t>(s)] = best_group[k];
      group_[best_group[k]].push_back(s);
      for (const int c : children[static_cast<std::size_t>(s)]) stack.push_back(c);
    }
  }
  for (auto* g : {&group_[0], &group_[1]}) std::sort(g->begin(), g->end());
  top_ = best_top;
  std::sort(top_.begin(), top_.end());
  top_pos_.assign(n_, -1);
  for (const int s : top_)
    for (int j = v.super[s]; j < v.super[s + 1]; ++j)
      top_pos_[static_cast<std::size_t>(j)] = top_cols_++;
  // Each group supernode's rows below its diagonal block: first its own
  // group's, then T's (ancestors); anything else means the cut is wrong.
  first_top_.assign(nsuper_, 0);
  for (int g = 0; g < 2; ++g)
    for (const int s : group_[g]) {
      const int nscol = v.super[s + 1] - v.super[s];
      const int* r = v.rows + v.pi[s] + nscol;
      const int below = v.pi[s + 1] - v.pi[s] - nscol;
      int ii = 0;
      while (ii < below &&
             owner[static_cast<std::size_t>(col_super[static_cast<std::size_t>(r[ii])])] == g)
        ++ii;
      first_top_[static_cast<std::size_t>(s)] = ii;
      for (; ii < below; ++ii)
        if (top_pos_[static_cast<std::size_t>(r[ii])] < 0) return;
    }
  for (const int s : top_) {
    const int nscol = v.super[s + 1] - v.super[s];
    for (int k = v.pi[s] + nscol; k < v.pi[s + 1]; ++k)
      if (top_pos_[static_cast<std::size_t>(v.rows[k])] < 0) return;
  }
  top_col_.resize(static_cast<std::size_t>(top_cols_));
  for (std::size_t j = 0; j < n_; ++j)
    if (top_pos_[j] >= 0) top_col_[static_cast<std::size_t>(top_pos_[j])] = static_cast<int>(j);
  work_.assign(2 * (max_rows_below_ + static_cast<std::size_t>(top_cols_)), 0.0);
  usable_ = true;
}

void SupernodalSolve::solve(const cholmod_factor& l, double* x) const {
  const View v(l);
  const std::size_t stride = max_rows_below_ + static_cast<std::size_t>(top_cols_);
  // Forward step of supernode s: x1 = L1^-1 x1, then the rows below get
  // -L2 x1: rows [0, split) into x, rows [split, below) into acc (T buffer).
  auto forward = [&](int s, int split, double* e, double* acc) {
    const int k1 = v.super[s], nscol = v.super[s + 1] - k1;
    const int nsrow = v.pi[s + 1] - v.pi[s], below = nsrow - nscol;
    const double* a = v.x + v.px[s];
    double* x1 = x + k1;
    trsv_lower(nscol, a, nsrow, x1);
    if (below == 0) return;
    const int* r = v.rows + v.pi[s] + nscol;
    for (int ii = 0; ii < split; ++ii) e[ii] = x[r[ii]];
    for (int ii = split; ii < below; ++ii) e[ii] = 0.0;
    gemv_subtract(below, nscol, a + nscol, nsrow, x1, e);
    for (int ii = 0; ii < split; ++ii) x[r[ii]] = e[ii];
    for (int ii = split; ii < below; ++ii) acc[top_pos_[static_cast<std::size_t>(r[ii])]] += e[ii];
  };
  // Backward step: x1 -= L2^T x_below, x1 = L1^-T x1.
  auto backward = [&](int s, double* e) {
    const int k1 = v.super[s], nscol = v.super[s + 1] - k1;
    const int nsrow = v.pi[s + 1] - v.pi[s], below = nsrow - nscol;
    const double* a = v.x + v.px[s];
    double* x1 = x + k1;
    if (below > 0) {
      const int* r = v.rows + v.pi[s] + nscol;
      for (int ii = 0; ii < below; ++ii) e[ii] = x[r[ii]];
      gemv_transposed_subtract(below, nscol, a + nscol, nsrow, e, x1);
    }
    trsv_lower_transposed(nscol, a, nsrow, x1);
  };
  double* work = work_.data();
  const int threads = std::min(2, omp_get_max_threads());
#pragma omp parallel num_threads(threads)
  {
#pragma omp for schedule(static, 1)
    for (int g = 0; g < 2; ++g) {
      double* e = work + static_cast<std::size_t>(g) * stride;
      double* acc = e + max_rows_below_;
      std::fill(acc, acc + top_cols_, 0.0);
      for (const int s : group_[g]) forward(s, first_top_[static_cast<std::size_t>(s)], e, acc);
    }
#pragma omp single
    {
      const double* acc0 = work + max_rows_below_;
      const double* acc1 = acc0 + stride;
      for (int k = 0; k < top_cols_; ++k) {
        double& xk = x[top_col_[static_cast<std::size_t>(k)]];
        xk += acc0[k];
        xk += acc1[k];
      }
      for (const int s : top_) {
        const int nscol = v.super[s + 1] - v.super[s];
        forward(s, v.pi[s + 1] - v.pi[s] - nscol, work, nullptr);
      }
      for (auto it = top_.rbegin(); it != top_.rend(); ++it) backward(*it, work);
    }
#pragma omp for schedule(static, 1)
    for (int g = 0; g < 2; ++g) {
      double* e = work + static_cast<std::size_t>(g) * stride;
      const auto& grp = group_[g];
      for (auto it = grp.rbegin(); it != grp.rend(); ++it) backward(*it, e);
    }
  }
}

}  // namespace trackbed::continuum::detail
