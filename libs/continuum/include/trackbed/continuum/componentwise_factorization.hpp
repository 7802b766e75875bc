#pragma once
/// \file
/// Factorisation of a matrix of the form A = m (x) I_3 (3 DOFs per node, dof = 3 node +
/// component, every 3x3 node block a multiple of the identity): the consistent mass
/// matrix of the hex20 model (DESIGN.md §4). Such a matrix decouples by component, so
/// on the free DOFs A x = b is three scalar systems m_c x_c = b_c, one per component c
/// on the nodes whose c-DOF is free. Their Cholesky factors together hold fewer than
/// half the entries of A's own factor, and each solve streams as much less (reference
/// mesh: 3.19M against 7.10M nonzeros, solve 2x faster; docs/notes/fem.md).

#include "trackbed/continuum/sparse_factorization.hpp"

#include <array>
#include <cstdint>
#include <vector>

namespace trackbed::continuum {

/// The three component factorisations of a matrix A = m (x) I_3.
class ComponentwiseFactorization {
 public:
  /// Factorises A's free-DOF block component by component (constrained[i] != 0: DOF i
  /// is constrained, as SparseFactorization::factorize). Returns false, and holds no
  /// factor, if A is not of the form m (x) I_3 (has_scalar_blocks()); the caller then
  /// factorises A itself. Throws std::invalid_argument on a size mismatch,
  /// std::runtime_error if a component's free block is singular.
  bool factorize(const SparseMatrix& a, const std::vector<std::uint8_t>& constrained);
  /// Solves A x = b (full-size vectors; x_i = b_i at constrained DOFs, as
  /// SparseFactorization::solve). Throws std::logic_error before factorize succeeded.
  [[nodiscard]] Eigen::VectorXd solve(const Eigen::VectorXd& b) const;
  /// True once factorize() succeeded.
  [[nodiscard]] bool ready() const { return ready_; }
  /// Nonzeros of the three Cholesky factors together.
  [[nodiscard]] double factor_nonzeros() const;

 private:
  SparseMatrix nodes_;  ///< m: the node-level matrix
  std::array<SparseFactorization, 3> component_;
  bool ready_ = false;
};

}  // namespace trackbed::continuum
