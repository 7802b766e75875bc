#pragma once
/// \file
/// Sparse direct solution of the assembled FE systems (DESIGN.md §4): CHOLMOD's
/// supernodal Cholesky (through Eigen::CholmodSupernodalLLT) for symmetric
/// positive definite matrices, Eigen's SparseLU for non-symmetric ones
/// (non-associated Drucker–Prager); when Cholesky finds a symmetric matrix not
/// positive definite (a plastic tangent near a limit state), CHOLMOD's
/// simplicial LDL^T is tried before SparseLU.
/// The symbolic analysis is done once per pattern; `factorize` is called only
/// when the matrix values changed, and `solve` reuses the factor.

#include "trackbed/continuum/model.hpp"

#include <memory>

namespace trackbed::continuum {

/// Applies Dirichlet constraints by symmetric elimination: rows and columns of
/// constrained DOFs are zeroed and their diagonal set to `diagonal` (in place).
void eliminate_constraints(SparseMatrix& a, const std::vector<std::uint8_t>& constrained,
                           double diagonal = 1.0);

/// A reusable sparse factorisation.
class SparseFactorization {
 public:
  SparseFactorization();
  ~SparseFactorization();
  SparseFactorization(SparseFactorization&&) noexcept;
  SparseFactorization& operator=(SparseFactorization&&) noexcept;

  /// Factorises `a` (pattern analysed on the first call). With symmetric = true
  /// CHOLMOD Cholesky is tried first (upper triangle read); if it fails, or with
  /// symmetric = false, SparseLU (LDL^T in between for symmetric matrices). Throws
  /// std::runtime_error if `a` is singular.
  void factorize(const SparseMatrix& a, bool symmetric);
  /// Solves a x = b with the last factor.
  [[nodiscard]] Eigen::VectorXd solve(const Eigen::VectorXd& b) const;
  /// True once a factor is available.
  [[nodiscard]] bool ready() const { return ready_; }
  /// True if the last factor is CHOLMOD's Cholesky (else SparseLU).
  [[nodiscard]] bool is_cholesky() const { return cholesky_used_; }
  /// Number of numeric factorisations done so far.
  [[nodiscard]] long factorizations() const { return count_; }

 private:
  struct Impl;
  enum class Kind { Cholesky, Ldlt, Lu };
  std::unique_ptr<Impl> impl_;
  Kind kind_ = Kind::Cholesky;
  bool ready_ = false;
  bool cholesky_used_ = false;
  long count_ = 0;
};

}  // namespace trackbed::continuum
