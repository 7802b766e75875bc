#include "trackbed/continuum/componentwise_factorization.hpp"

#include "trackbed/continuum/symmetric_product.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace trackbed::continuum {

bool ComponentwiseFactorization::factorize(const SparseMatrix& a,
                                           const std::vector<std::uint8_t>& constrained) {
  ready_ = false;
  if (a.rows() != a.cols() || static_cast<std::size_t>(a.cols()) != constrained.size())
    throw std::invalid_argument(fmt::format(
        "ComponentwiseFactorization::factorize: a {}x{} matrix with {} constraint flags", a.rows(),
        a.cols(), constrained.size()));
  if (!a.isCompressed() || !has_scalar_blocks(a)) return false;
  // m from the x-component columns: node column n is A's column 3n, whose entries
  // come in row triples (3b, 3b+1, 3b+2) per neighbour node b (has_scalar_blocks).
  const Eigen::Index nn = a.cols() / 3;
  const int* outer = a.outerIndexPtr();
  const int* inner = a.innerIndexPtr();
  const double* val = a.valuePtr();
  nodes_.resize(nn, nn);
  std::vector<Eigen::Triplet<double, int>> t;
  t.reserve(static_cast<std::size_t>(a.nonZeros() / 9));
  for (Eigen::Index n = 0; n < nn; ++n)
    for (int k = outer[3 * n]; k < outer[3 * n + 1]; k += 3)
      t.emplace_back(inner[k] / 3, static_cast<int>(n), val[k]);
  nodes_.setFromTriplets(t.begin(), t.end());
  for (int c = 0; c < 3; ++c) {
    std::vector<std::uint8_t> fixed(static_cast<std::size_t>(nn));
    for (Eigen::Index n = 0; n < nn; ++n)
      fixed[static_cast<std::size_t>(n)] = constrained[static_cast<std::size_t>(3 * n + c)];
    component_[static_cast<std::size_t>(c)].factorize(nodes_, fixed, true);
  }
  ready_ = true;
  return true;
}

Eigen::VectorXd ComponentwiseFactorization::solve(const Eigen::VectorXd& b) const {
  if (!ready_) throw std::logic_error("ComponentwiseFactorization::solve called before factorize");
  if (b.size() != 3 * nodes_.cols())
    throw std::invalid_argument(
        fmt::format("ComponentwiseFactorization::solve: b has {} entries, the matrix {}", b.size(),
                    3 * nodes_.cols()));
  const Eigen::Index nn = nodes_.cols();
  Eigen::VectorXd x(b.size()), bc(nn);
  for (int c = 0; c < 3; ++c) {
    for (Eigen::Index n = 0; n < nn; ++n) bc[n] = b[3 * n + c];
    const Eigen::VectorXd xc = component_[static_cast<std::size_t>(c)].solve(bc);
    for (Eigen::Index n = 0; n < nn; ++n) x[3 * n + c] = xc[n];
  }
  return x;
}

double ComponentwiseFactorization::factor_nonzeros() const {
  double s = 0.0;
  for (const auto& f : component_) s += f.factor_nonzeros();
  return s;
}

}  // namespace trackbed::continuum
