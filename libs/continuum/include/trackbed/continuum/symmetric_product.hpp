#pragma once
/// \file
/// Parallel, deterministic sparse matrix-vector products y = A x with the
/// assembled symmetric matrices of the solvers (mass M [kg], elastic stiffness
/// K_0 [N/m], the linear blocks' K_lin [N/m]; DESIGN.md §4). Eigen's product of
/// a column-major matrix scatters column by column (y_i += A_ij x_j) and runs
/// on one thread; for an exactly symmetric A, y = A^T x, so each y_j is the
/// gather A(:,j) . x, written by one thread only. The node-block structure of
/// the patterns (dof = 3 node + component, rows in whole 3x3 node blocks) lets
/// one pass over a node's row list serve its three columns.
///
/// Each y_j is summed in a fixed order (the column's row order) whatever the
/// thread count or partition, so results are bit-identical for any number of
/// two or more OpenMP threads (they differ from Eigen's scatter product by
/// rounding only). With one thread available (one OpenMP thread, or a call
/// from inside a parallel region) apply() is Eigen's product: on one core the
/// gather measured 1.62 ms against Eigen's 1.39 ms for the reference mass
/// matrix (2.9M nonzeros), 0.66-0.76 ms on two.

#include "trackbed/continuum/model.hpp"

namespace trackbed::continuum {

/// y = A x for one sparse matrix that stays unchanged while bound.
class SymmetricProduct {
 public:
  /// Unbound (apply() throws).
  SymmetricProduct() = default;
  /// Binds to `a` (kept by pointer: it must outlive the product and keep its
  /// pattern and values). Checks once, in O(nnz log), that `a` is compressed,
  /// square, node-blocked and exactly symmetric (A_ij == A_ji bit for bit);
  /// otherwise apply() falls back to Eigen's serial product.
  explicit SymmetricProduct(const SparseMatrix& a);

  /// True once bound.
  [[nodiscard]] bool bound() const { return a_ != nullptr; }
  /// The bound matrix (nullptr if unbound).
  [[nodiscard]] const SparseMatrix* matrix() const { return a_; }
  /// True if the bound matrix admits the parallel node-block gather (exactly
  /// symmetric, node-blocked), which apply() uses when two or more threads
  /// are available; false: always Eigen's product.
  [[nodiscard]] bool gather() const { return gather_; }

  /// y = A x (y resized; x and y must not alias). OpenMP over node columns
  /// split by nonzeros (matrices of >= 30,000 nonzeros, two or more threads
  /// available; else Eigen's serial product); throws
  /// std::logic_error if unbound, std::invalid_argument on a size mismatch.
  void apply(const Eigen::VectorXd& x, Eigen::VectorXd& y) const;
  /// A x as a new vector.
  [[nodiscard]] Eigen::VectorXd operator*(const Eigen::VectorXd& x) const {
    Eigen::VectorXd y;
    apply(x, y);
    return y;
  }

 private:
  const SparseMatrix* a_ = nullptr;
  bool gather_ = false;
};

/// True if `a` is compressed and square and has the node-block structure of
/// the model patterns: 3 columns per node with identical row lists made of
/// whole node blocks (rows 3 m, 3 m + 1, 3 m + 2 in sequence).
[[nodiscard]] bool is_node_blocked(const SparseMatrix& a);
/// True if the node-blocked matrix `a` is exactly symmetric: the pattern is
/// symmetric and A_ij == A_ji bit for bit.
[[nodiscard]] bool is_exactly_symmetric(const SparseMatrix& a);

}  // namespace trackbed::continuum
