#include "trackbed/continuum/sparse_factorization.hpp"

#include <fmt/format.h>
#include <Eigen/CholmodSupport>
#include <Eigen/SparseLU>

#include <stdexcept>

namespace trackbed::continuum {

void eliminate_constraints(SparseMatrix& a, const std::vector<std::uint8_t>& constrained,
                           double diagonal) {
  if (static_cast<std::size_t>(a.cols()) != constrained.size())
    throw std::invalid_argument("eliminate_constraints: matrix and constraint sizes differ");
  for (Eigen::Index j = 0; j < a.outerSize(); ++j) {
    const bool cj = constrained[static_cast<std::size_t>(j)] != 0;
    for (SparseMatrix::InnerIterator it(a, j); it; ++it) {
      if (cj || constrained[static_cast<std::size_t>(it.row())]) {
        it.valueRef() = (it.row() == j) ? diagonal : 0.0;
      }
    }
  }
}

struct SparseFactorization::Impl {
  Eigen::CholmodSupernodalLLT<SparseMatrix, Eigen::Lower> llt;
  bool llt_analyzed = false;
  Eigen::SparseLU<SparseMatrix, Eigen::COLAMDOrdering<int>> lu;
  bool lu_analyzed = false;
};

SparseFactorization::SparseFactorization() : impl_(std::make_unique<Impl>()) {}
SparseFactorization::~SparseFactorization() = default;
SparseFactorization::SparseFactorization(SparseFactorization&&) noexcept = default;
SparseFactorization& SparseFactorization::operator=(SparseFactorization&&) noexcept = default;

void SparseFactorization::factorize(const SparseMatrix& a, bool symmetric) {
  ready_ = false;
  ++count_;
  if (symmetric) {
    if (!impl_->llt_analyzed) {
      impl_->llt.analyzePattern(a);
      impl_->llt_analyzed = true;
    }
    impl_->llt.factorize(a);
    if (impl_->llt.info() == Eigen::Success) {
      cholesky_used_ = true;
      ready_ = true;
      return;
    }
  }
  if (!impl_->lu_analyzed) {
    impl_->lu.analyzePattern(a);
    impl_->lu_analyzed = true;
  }
  impl_->lu.factorize(a);
  if (impl_->lu.info() != Eigen::Success)
    throw std::runtime_error(fmt::format(
        "SparseFactorization: the system matrix is singular ({}); check that the boundary "
        "conditions remove every rigid-body motion",
        impl_->lu.lastErrorMessage()));
  cholesky_used_ = false;
  ready_ = true;
}

Eigen::VectorXd SparseFactorization::solve(const Eigen::VectorXd& b) const {
  if (!ready_) throw std::logic_error("SparseFactorization::solve called before factorize");
  if (cholesky_used_) return impl_->llt.solve(b);
  return impl_->lu.solve(b);
}

}  // namespace trackbed::continuum
