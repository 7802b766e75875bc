#pragma once
// Two-way parallel forward/back substitution with CHOLMOD's supernodal LL^T
// factor (private to trackbed::continuum; DESIGN.md §4). CHOLMOD's own solve
// (cholmod_super_lsolve / ltsolve) walks the supernodes one after another and
// streams the whole factor twice: memory bound and serial (measured: ~60 % of a
// linear Newmark step of the reference mesh, L with 7.1 M nonzeros).
//
// The supernodal elimination tree is cut into a "top" set T (closed under
// ancestors: the top separators of the nested dissection) and the subtrees
// hanging below it, which are dealt out to two groups of about equal factor
// size. A column's rows are its ancestors', so a subtree's supernodes update
// only their own subtree and T:
//  - forward L y = b: each group solves its subtrees, adding the updates of T
//    rows into a buffer of its own; the two buffers are added to b_T in a fixed
//    order (group 0, then group 1); then T is solved on one thread;
//  - backward L^T x = y: T first (one thread), then each group its subtrees
//    (they read only T and their own columns).
// The dense kernels are the process's BLAS dtrsv/dgemv (CHOLMOD's), one thread
// each; the backward substitution repeats CHOLMOD's arithmetic exactly, the
// forward one differs in the order of T's updates only. The work split depends
// only on the factor's structure, and a single thread runs the two groups one
// after the other with the same arithmetic, so the result is bit-identical for
// any thread count (it differs from cholmod_solve by rounding only).

#include <cholmod.h>

#include <cstdint>
#include <vector>

namespace trackbed::continuum::detail {

/// The schedule of the two-way supernodal solve for one symbolic factor.
class SupernodalSolve {
 public:
  /// Builds the schedule for a supernodal LL^T factor `l` (real, int indices).
  /// usable() is false when the factor is not of that kind, the process has no
  /// BLAS dtrsv_/dgemv_ symbols, or the tree does not split well (the two-way
  /// estimate saves less than 20 % of the factor traffic); the caller then
  /// uses cholmod_solve.
  explicit SupernodalSolve(const cholmod_factor& l);
  SupernodalSolve() = default;

  /// True if solve() may be used with factors of this structure.
  [[nodiscard]] bool usable() const { return usable_; }
  /// Estimated parallel share: (T + larger group) / total factor entries.
  [[nodiscard]] double critical_fraction() const { return critical_fraction_; }
  /// Supernodes in T and in the two groups (diagnostics, tests).
  [[nodiscard]] std::size_t top_supernodes() const { return top_.size(); }
  /// Supernodes of group g (0 or 1).
  [[nodiscard]] std::size_t group_supernodes(int g) const {
    return group_[static_cast<std::size_t>(g)].size();
  }

  /// Solves L L^T x = b in the factor's permuted numbering: x holds P b on
  /// entry (x[k] = b[Perm[k]]) and the permuted solution on return. `l` must
  /// have the structure the schedule was built for (numeric values may have
  /// changed). Runs on up to two OpenMP threads.
  void solve(const cholmod_factor& l, double* x) const;

 private:
  bool usable_ = false;
  double critical_fraction_ = 1.0;
  std::size_t n_ = 0, nsuper_ = 0;
  std::vector<int> top_;              ///< T supernodes, increasing
  std::vector<int> group_[2];         ///< each group's supernodes, increasing
  std::vector<int> top_pos_;          ///< column -> position in the T buffer, or -1
  std::vector<int> top_col_;          ///< position in the T buffer -> column
  std::vector<int> first_top_;        ///< per supernode: first of its rows (below the
                                      ///< diagonal block) that lies in T
  int top_cols_ = 0;                  ///< columns of T
  std::size_t max_rows_below_ = 0;    ///< largest off-diagonal row count
  mutable std::vector<double> work_;  ///< 2 x (E buffer + T buffer)
};

}  // namespace trackbed::continuum::detail
