// Model construction: validation, geometry check, sparsity pattern, scatter map, colouring.
#include "trackbed/continuum/model.hpp"

#include "trackbed/continuum/hex20.hpp"

#include "huge_pages.hpp"
#include "model_internal.hpp"

#include <fmt/format.h>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace trackbed::continuum {

using model_detail::element_coords;
using model_detail::Mat3x20;
using model_detail::table27;

Model::Model(Mesh mesh, std::vector<Region> regions, ModelOptions options)
    : mesh_(std::move(mesh)), regions_(std::move(regions)), options_(options) {
  const std::size_t ne = mesh_.elements.size(), nn = mesh_.nodes.size();
  if (ne == 0) throw std::invalid_argument("Model: the mesh has no elements");
  if (mesh_.element_block.size() != ne)
    throw std::invalid_argument(fmt::format(
        "Model: mesh.element_block has {} entries for {} elements (one block index per element "
        "is needed)",
        mesh_.element_block.size(), ne));
  std::int32_t max_block = 0;
  for (std::size_t e = 0; e < ne; ++e) {
    const auto blk = mesh_.element_block[e];
    if (blk < 0)
      throw std::invalid_argument(fmt::format("Model: element {} has negative block {}", e, blk));
    max_block = std::max(max_block, blk);
    for (int i = 0; i < 20; ++i) {
      const auto n = mesh_.elements[e][static_cast<std::size_t>(i)];
      if (n < 0 || static_cast<std::size_t>(n) >= nn)
        throw std::invalid_argument(
            fmt::format("Model: element {} node {} is {}, outside the {} mesh nodes", e, i, n, nn));
    }
  }
  if (regions_.size() <= static_cast<std::size_t>(max_block))
    throw std::invalid_argument(
        fmt::format("Model: {} regions given but the mesh uses block {}; give one Region per block",
                    regions_.size(), max_block));
  for (std::size_t r = 0; r < regions_.size(); ++r) {
    validate(regions_[r].material);
    if (!(regions_[r].density >= 0.0) || !std::isfinite(regions_[r].density))
      throw std::invalid_argument(fmt::format(
          "Model: region {} density must be >= 0 kg/m^3, got {}", r, regions_[r].density));
    linear_ = linear_ && continuum::is_linear(regions_[r].material);
    if (continuum::is_linear(regions_[r].material) &&
        std::find(mesh_.element_block.begin(), mesh_.element_block.end(),
                  static_cast<std::int32_t>(r)) != mesh_.element_block.end())
      has_linear_blocks_ = true;
    symmetric_ = symmetric_ && symmetric_tangent(regions_[r].material);
  }
  if (!(options_.min_jacobian_ratio >= 0.0 && options_.min_jacobian_ratio < 1.0))
    throw std::invalid_argument("Model: min_jacobian_ratio must lie in [0, 1)");
  gauss_per_element_ = options_.integration == Integration::Full ? 27 : 8;
  check_geometry();
  constrained_.assign(3 * nn, 0);
  prescribed_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(3 * nn));
  build_pattern();
  committed_.assign(ne * static_cast<std::size_t>(gauss_per_element_), MaterialPoint{});
  trial_ = committed_;
}

void Model::check_geometry() const {
  // det J is sampled at the 27 Gauss points and at the 20 nodes: an element can
  // be inverted near a corner while all its Gauss points are still positive.
  static const std::array<Mat3x20, 47> samples = [] {
    std::array<Mat3x20, 47> s{};
    for (std::size_t q = 0; q < 27; ++q) s[q] = table27().dn[q];
    for (std::size_t i = 0; i < 20; ++i) {
      const auto& c = hex20::kNodeCoords[i];
      const auto d = hex20::shape_derivatives(c[0], c[1], c[2]);
      for (int a = 0; a < 20; ++a)
        for (int k = 0; k < 3; ++k)
          s[27 + i](k, a) = d[static_cast<std::size_t>(k)][static_cast<std::size_t>(a)];
    }
    return s;
  }();
  auto natural = [](std::size_t q) {
    if (q < 27)
      return std::array<double, 3>{hex20::kGauss3[q].xi, hex20::kGauss3[q].eta,
                                   hex20::kGauss3[q].zeta};
    return hex20::kNodeCoords[q - 27];
  };
  for (std::size_t e = 0; e < mesh_.elements.size(); ++e) {
    const Mat3x20 x = element_coords(mesh_, static_cast<std::int32_t>(e));
    double dmin = std::numeric_limits<double>::max(), dmax = 0.0;
    std::size_t qmin = 0;
    for (std::size_t q = 0; q < samples.size(); ++q) {
      const double det = Eigen::Matrix3d(samples[q].lazyProduct(x.transpose())).determinant();
      dmax = std::max(dmax, det);
      if (det < dmin || std::isnan(det)) {
        dmin = det;
        qmin = q;
      }
    }
    const auto g = natural(qmin);
    const char* where = qmin < 27 ? "Gauss point" : "node";
    if (!(dmin > 0.0))
      throw std::invalid_argument(fmt::format(
          "Model: element {} is inverted: Jacobian determinant {:.6g} m^3 at {} ({:.3f}, {:.3f}, "
          "{:.3f}); check its node order (mesh.hpp) and coordinates",
          element_id(mesh_, static_cast<std::int64_t>(e)), dmin, where, g[0], g[1], g[2]));
    if (dmin < options_.min_jacobian_ratio * dmax)
      throw std::invalid_argument(fmt::format(
          "Model: element {} is badly distorted: Jacobian determinant {:.6g} m^3 at {} ({:.3f}, "
          "{:.3f}, {:.3f}) is {:.3g} of its largest {:.6g} (limit ModelOptions::min_jacobian_ratio "
          "= {}); move its mid-edge nodes or refine",
          element_id(mesh_, static_cast<std::int64_t>(e)), dmin, where, g[0], g[1], g[2],
          dmin / dmax, dmax, options_.min_jacobian_ratio));
  }
}

void Model::build_pattern() {
  const std::size_t nn = mesh_.nodes.size(), ne = mesh_.elements.size();
  // Node adjacency (nodes sharing an element), sorted.
  std::vector<std::vector<std::int32_t>> node_elems(nn);
  for (std::size_t e = 0; e < ne; ++e)
    for (auto n : mesh_.elements[e])
      node_elems[static_cast<std::size_t>(n)].push_back(static_cast<std::int32_t>(e));
  std::vector<std::vector<std::int32_t>> adj(nn);
  for (std::size_t n = 0; n < nn; ++n) {
    auto& a = adj[n];
    for (auto e : node_elems[n])
      for (auto m : mesh_.elements[static_cast<std::size_t>(e)]) a.push_back(m);
    std::sort(a.begin(), a.end());
    a.erase(std::unique(a.begin(), a.end()), a.end());
  }
  // CSC arrays of the 3N x 3N pattern: column 3n+c holds rows 3m+{0,1,2}, m in adj[n].
  const Eigen::Index ndof = static_cast<Eigen::Index>(3 * nn);
  std::vector<int> outer(3 * nn + 1, 0);
  for (std::size_t n = 0; n < nn; ++n)
    for (int c = 0; c < 3; ++c)
      outer[3 * n + static_cast<std::size_t>(c) + 1] = static_cast<int>(3 * adj[n].size());
  for (std::size_t i = 0; i < 3 * nn; ++i) outer[i + 1] += outer[i];
  const std::size_t nnz = static_cast<std::size_t>(outer.back());
  if (nnz > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw std::invalid_argument("Model: the stiffness pattern exceeds 2^31 nonzeros");
  pattern_.resize(ndof, ndof);
  pattern_.resizeNonZeros(static_cast<Eigen::Index>(nnz));
  detail::advise_huge_pages(pattern_);
  std::copy(outer.begin(), outer.end(), pattern_.outerIndexPtr());
  for (std::size_t n = 0; n < nn; ++n)
    for (std::size_t c = 0; c < 3; ++c) {
      int* rows = pattern_.innerIndexPtr() + outer[3 * n + c];
      for (std::size_t k = 0; k < adj[n].size(); ++k)
        for (int r = 0; r < 3; ++r) rows[3 * k + static_cast<std::size_t>(r)] = 3 * adj[n][k] + r;
    }
  std::fill(pattern_.valuePtr(), pattern_.valuePtr() + nnz, 0.0);
  // Block scatter map: for element node pair (a, b), the offset 3k of node a's
  // rows inside the columns of node b (k = position of a in adj[b]). 400 ints
  // per element instead of 3600 value indices.
  scatter_.resize(ne * 400);
#pragma omp parallel for schedule(static)
  for (std::size_t e = 0; e < ne; ++e) {
    const auto& conn = mesh_.elements[e];
    for (int bj = 0; bj < 20; ++bj) {
      const auto& col_nodes = adj[static_cast<std::size_t>(conn[static_cast<std::size_t>(bj)])];
      for (int ai = 0; ai < 20; ++ai) {
        const auto na = conn[static_cast<std::size_t>(ai)];
        const auto k = static_cast<int>(std::lower_bound(col_nodes.begin(), col_nodes.end(), na) -
                                        col_nodes.begin());
        scatter_[e * 400 + static_cast<std::size_t>(bj * 20 + ai)] = 3 * k;
      }
    }
  }
  // Greedy element colouring: elements of one colour share no node, so their
  // scatter-adds never collide (race-free and deterministic).
  std::vector<int> colour(ne, -1);
  std::vector<int> mark;
  for (std::size_t e = 0; e < ne; ++e) {
    mark.assign(mark.size(), 0);
    for (auto n : mesh_.elements[e])
      for (auto o : node_elems[static_cast<std::size_t>(n)]) {
        const int c = colour[static_cast<std::size_t>(o)];
        if (c >= 0) {
          if (static_cast<std::size_t>(c) >= mark.size())
            mark.resize(static_cast<std::size_t>(c) + 1, 0);
          mark[static_cast<std::size_t>(c)] = 1;
        }
      }
    int c = 0;
    while (static_cast<std::size_t>(c) < mark.size() && mark[static_cast<std::size_t>(c)]) ++c;
    colour[e] = c;
    if (static_cast<std::size_t>(c) >= colours_.size())
      colours_.resize(static_cast<std::size_t>(c) + 1);
    colours_[static_cast<std::size_t>(c)].push_back(static_cast<std::int32_t>(e));
  }
}

void Model::scatter_add(const Eigen::Matrix<double, 60, 60>& ke, std::int32_t e,
                        double* values) const {
  const std::int32_t* sc = scatter_.data() + static_cast<std::size_t>(e) * 400;
  const int* outer = pattern_.outerIndexPtr();
  const auto& conn = mesh_.elements[static_cast<std::size_t>(e)];
  for (int b = 0; b < 20; ++b)
    for (int cb = 0; cb < 3; ++cb) {
      const int start = outer[3 * conn[static_cast<std::size_t>(b)] + cb];
      const double* kc = ke.col(3 * b + cb).data();
      for (int a = 0; a < 20; ++a) {
        double* v = values + start + sc[20 * b + a];
        v[0] += kc[3 * a];
        v[1] += kc[3 * a + 1];
        v[2] += kc[3 * a + 2];
      }
    }
}

}  // namespace trackbed::continuum
