#include "trackbed/continuum/sparse_factorization.hpp"

#include <fmt/format.h>
#include <Eigen/CholmodSupport>
#include <Eigen/SparseLU>

#include <omp.h>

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

namespace {
/// Below this many unknowns the BLAS calls inside CHOLMOD run on one thread: an
/// OpenMP-threaded BLAS (Debian's openblas-openmp reads omp_get_max_threads()
/// at every call) spends far more in barriers than in the small dense kernels
/// of a factor up to the reference mesh (20,031 unknowns), above all on a loaded
/// machine (measured: a 1,300-unknown
/// plastic problem 14 s serial vs. 580 s with 2 threads at load 20).
constexpr Eigen::Index kSerialBlasBelow = 200000;

/// Scoped omp_set_num_threads(1) for small systems.
class SerialBlasScope {
 public:
  explicit SerialBlasScope(Eigen::Index n)
      : saved_(omp_get_max_threads()), active_(n < kSerialBlasBelow) {
    if (active_) omp_set_num_threads(1);
  }
  ~SerialBlasScope() {
    if (active_) omp_set_num_threads(saved_);
  }
  SerialBlasScope(const SerialBlasScope&) = delete;
  SerialBlasScope& operator=(const SerialBlasScope&) = delete;

 private:
  int saved_;
  bool active_;
};
}  // namespace

struct SparseFactorization::Impl {
  Impl() {
    llt.cholmod().print = 0;  // failures are reported through info(), not stderr
    ldlt.cholmod().print = 0;
  }
  Eigen::CholmodSupernodalLLT<SparseMatrix, Eigen::Upper> llt;
  bool llt_analyzed = false;
  Eigen::CholmodSimplicialLDLT<SparseMatrix, Eigen::Upper> ldlt;
  bool ldlt_analyzed = false;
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
  const SerialBlasScope serial(a.rows());
  if (symmetric) {
    if (!impl_->llt_analyzed) {
      impl_->llt.analyzePattern(a);
      impl_->llt_analyzed = true;
    }
    impl_->llt.factorize(a);
    if (impl_->llt.info() == Eigen::Success) {
      kind_ = Kind::Cholesky;
      cholesky_used_ = true;
      ready_ = true;
      return;
    }
    // Semi-definite or mildly indefinite (a plastic tangent near a limit
    // state): LDL^T handles negative and tiny pivots without pivoting.
    if (!impl_->ldlt_analyzed) {
      impl_->ldlt.analyzePattern(a);
      impl_->ldlt_analyzed = true;
    }
    impl_->ldlt.factorize(a);
    if (impl_->ldlt.info() == Eigen::Success) {
      kind_ = Kind::Ldlt;
      cholesky_used_ = false;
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
  kind_ = Kind::Lu;
  cholesky_used_ = false;
  ready_ = true;
}

Eigen::VectorXd SparseFactorization::solve(const Eigen::VectorXd& b) const {
  if (!ready_) throw std::logic_error("SparseFactorization::solve called before factorize");
  const SerialBlasScope serial(b.size());
  switch (kind_) {
    case Kind::Cholesky:
      return impl_->llt.solve(b);
    case Kind::Ldlt:
      return impl_->ldlt.solve(b);
    case Kind::Lu:
      break;
  }
  return impl_->lu.solve(b);
}

}  // namespace trackbed::continuum
