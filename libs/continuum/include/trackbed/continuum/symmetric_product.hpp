#pragma once
/// \file
/// Parallel, deterministic sparse matrix-vector products y = A x with the
/// assembled symmetric matrices of the solvers (mass M [kg], elastic stiffness
/// K_0 [N/m], the linear blocks' K_lin [N/m]; DESIGN.md §4). The products are
/// memory-bound (inside a Newmark step, between the solve's sweeps over the
/// factor, the 2.9M-nonzero K_0 of the reference mesh streams from memory at
/// ~1.5 ms per product), so both paths read less than the CSC matrix:
///
/// - A = m (x) I_3 (the consistent mass: the same scalar node matrix m for
///   each component, the off-component entries of its 3x3 blocks exact
///   zeros) goes through a copy of m, one value per node block instead of
///   nine;
/// - any other exactly symmetric node-blocked matrix (K_0, K_lin: the
///   isotropic element kernel makes them symmetric bit for bit) through a
///   copy of its upper block triangle (blocks B(m, n), m <= n, one row index
///   per block): each stored block serves y_n += B^T x_m (gather) and
///   y_m += B x_n (scatter), about half the values of A.
///
/// Both sum every y_i in a fixed order that does not depend on the thread
/// count (the half-stored path splits the columns into two fixed parts; the
/// second part's scatters into the first part's rows go through a buffer
/// added at the end), so results are bit-identical on 1, 2 or more threads;
/// they differ from Eigen's product by rounding only (tested to 1e-14).
/// Matrices that are not exactly symmetric or not node-blocked use Eigen's
/// product.

#include "trackbed/continuum/model.hpp"

#include <vector>

namespace trackbed::continuum {

/// y = A x for one sparse matrix that stays unchanged while bound.
class SymmetricProduct {
 public:
  /// Unbound (apply() throws).
  SymmetricProduct() = default;
  /// Binds to `a` (kept by pointer: it must outlive the product and keep its
  /// pattern; the values are copied at bind, so they must not change while
  /// bound). Checks once, in O(nnz log), that `a` is compressed, square,
  /// node-blocked and exactly symmetric (A_ij == A_ji bit for bit); otherwise
  /// apply() falls back to Eigen's serial product.
  explicit SymmetricProduct(const SparseMatrix& a);

  /// True once bound.
  [[nodiscard]] bool bound() const { return a_ != nullptr; }
  /// The bound matrix (nullptr if unbound).
  [[nodiscard]] const SparseMatrix* matrix() const { return a_; }
  /// True if the bound matrix is exactly symmetric and node-blocked: apply()
  /// uses the copy of m or of the upper block triangle; false: always
  /// Eigen's product.
  [[nodiscard]] bool gather() const { return gather_; }
  /// True if the bound matrix is A = m (x) I_3 (node-blocked, exactly
  /// symmetric, each 3x3 block a multiple of the identity bit for bit) and
  /// apply() uses the copy of m.
  [[nodiscard]] bool scalar_blocks() const { return !scalar_values_.empty(); }

  /// y = A x (y resized; x and y must not alias). OpenMP (two threads for
  /// the half-stored path) for matrices of >= 30,000 nonzeros when two or
  /// more threads are available outside a parallel region, else on the
  /// calling thread, with the same sums. Uses a workspace of the object: not
  /// for concurrent calls on one object. Throws std::logic_error if unbound,
  /// std::invalid_argument on a size mismatch.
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
  /// A = m (x) I_3: m's values per node block in A's column order (node n's
  /// blocks at scalar_values_[outer_[n] .. outer_[n+1])) and the blocks' row
  /// nodes times 3 (the first dof); empty otherwise.
  std::vector<double> scalar_values_;
  std::vector<int> scalar_rows_;
  std::vector<int> scalar_outer_;
  /// Otherwise (exactly symmetric): the upper block triangle, blocks B(m, n)
  /// with m <= n, nine values column-major per block, node n's blocks at
  /// [half_outer_[n], half_outer_[n+1]), half_rows_ = 3 m.
  std::vector<double> half_values_;
  std::vector<int> half_rows_;
  std::vector<int> half_outer_;
  /// First node of each fixed part (and the end), and the second part's
  /// scatters into the first part's rows (workspace of apply()).
  std::vector<Eigen::Index> split_;
  mutable std::vector<double> cross_;
};

/// True if `a` is compressed and square and has the node-block structure of
/// the model patterns: 3 columns per node with identical row lists made of
/// whole node blocks (rows 3 m, 3 m + 1, 3 m + 2 in sequence).
[[nodiscard]] bool is_node_blocked(const SparseMatrix& a);
/// True if the node-blocked matrix `a` is exactly symmetric: the pattern is
/// symmetric and A_ij == A_ji bit for bit.
[[nodiscard]] bool is_exactly_symmetric(const SparseMatrix& a);
/// True if every 3x3 block of the node-blocked matrix `a` is a multiple of the
/// identity: off-component entries exactly zero, the three diagonal entries
/// equal bit for bit (the assembled mass matrix: A = m (x) I_3).
[[nodiscard]] bool has_scalar_blocks(const SparseMatrix& a);

}  // namespace trackbed::continuum
