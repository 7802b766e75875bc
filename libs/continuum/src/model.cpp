#include "trackbed/continuum/model.hpp"

#include "trackbed/continuum/hex20.hpp"
#include "trackbed/continuum/quad8.hpp"

#include "huge_pages.hpp"

#include <fmt/format.h>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <type_traits>

namespace trackbed::continuum {
namespace {

/// Colours with fewer elements run serially: a parallel region costs more than
/// a few element kernels, above all on a loaded machine.
constexpr std::ptrdiff_t kMinParallelElements = 16;

using Mat3x20 = Eigen::Matrix<double, 3, 20>;
using Mat60 = Eigen::Matrix<double, 60, 60>;
using Vec60 = Eigen::Matrix<double, 60, 1>;

/// Shape functions and natural derivatives tabulated at the points of a rule.
template <std::size_t NG>
struct RuleTable {
  std::array<Eigen::Matrix<double, 20, 1>, NG> n;
  std::array<Mat3x20, NG> dn;
  std::array<double, NG> w;
  /// dN/dxi of every point side by side, transposed (columns 3q..3q+2: point q).
  Eigen::Matrix<double, 20, 3 * static_cast<int>(NG)> dnt;
  explicit RuleTable(const std::array<hex20::GaussPoint, NG>& g) {
    for (std::size_t q = 0; q < NG; ++q) {
      const auto s = hex20::shape(g[q].xi, g[q].eta, g[q].zeta);
      const auto d = hex20::shape_derivatives(g[q].xi, g[q].eta, g[q].zeta);
      for (int i = 0; i < 20; ++i) {
        n[q][i] = s[i];
        for (int k = 0; k < 3; ++k) dn[q](k, i) = d[k][i];
      }
      dnt.template middleCols<3>(3 * static_cast<Eigen::Index>(q)) = dn[q].transpose();
      w[q] = g[q].weight;
    }
  }
};

const RuleTable<27>& table27() {
  static const RuleTable<27> t(hex20::kGauss3);
  return t;
}
const RuleTable<8>& table8() {
  static const RuleTable<8> t(hex20::kGauss2);
  return t;
}

Mat3x20 element_coords(const Mesh& mesh, std::int32_t e) {
  Mat3x20 x;
  const auto& c = mesh.elements[static_cast<std::size_t>(e)];
  for (int i = 0; i < 20; ++i) x.col(i) = mesh.nodes[static_cast<std::size_t>(c[i])];
  return x;
}

/// Values stored per Gauss point by the geometry cache: dN/dx (3x20,
/// column-major) and det J.
constexpr std::size_t kGeometryStride = 61;

/// Jacobian J_kj = dx_j / dxi_k = dN (3x20) * X^T; returns dN/dx (3x20) and det J.
inline double physical_derivatives(const Mat3x20& dn, const Mat3x20& x, Mat3x20& dndx,
                                   Eigen::Matrix3d* jinv = nullptr) {
  const Eigen::Matrix3d j = dn.lazyProduct(x.transpose());
  const double det = j.determinant();
  const Eigen::Matrix3d ji = j.inverse();
  dndx.noalias() = ji.lazyProduct(dn);
  if (jinv) *jinv = ji;
  return det;
}

/// Drucker–Prager yield function f = sqrt(J2) + eta p - xi c at a stress, with the
/// scale of its terms (as DruckerPrager::update forms both).
struct YieldValue {
  double f = 0.0;      ///< [Pa]
  double scale = 0.0;  ///< max(|xi c|, |eta p|, sqrt(J2)) [Pa]
};
inline YieldValue yield_value(const Voigt& stress, const DruckerPrager& dp,
                              const DruckerPrager::Constants& cst) {
  const double p = mean_stress(stress), q = sqrt_j2(stress);
  return {q + cst.eta * p - cst.xi * dp.cohesion,
          std::max({std::abs(cst.xi * dp.cohesion), std::abs(cst.eta * p), q, 1e-300})};
}

/// Lame constants (lambda, mu) [Pa] of an isotropic law.
template <class Law>
inline std::pair<double, double> lame(const Law& law) {
  const double e = law.youngs_modulus, nu = law.poisson_ratio;
  return {e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu))};
}

/// Whether the tangent of the last update at a point is the elastic one.
inline bool elastic_tangent(const LinearElastic&, const MaterialPoint&) { return true; }
inline bool elastic_tangent(const DruckerPrager&, const MaterialPoint& p) {
  return p.mode == YieldMode::Elastic;
}

/// Engineering strain [xx, yy, zz, xy, yz, xz] of the element displacement ue
/// at a point with physical shape derivatives g (3x20): eps = B ue, from the
/// displacement gradient H_ik = sum_a u_ai g_ka.
inline Voigt point_strain(const Mat3x20& g, const Vec60& ue) {
  const Eigen::Map<const Mat3x20> u(ue.data());
  const Eigen::Matrix3d h = u.lazyProduct(g.transpose());
  Voigt eps;
  eps << h(0, 0), h(1, 1), h(2, 2), h(0, 1) + h(1, 0), h(1, 2) + h(2, 1), h(0, 2) + h(2, 0);
  return eps;
}

/// True if every point's trial stress from its committed state, for element
/// displacement ue, lies strictly inside the Drucker–Prager cone. The gradients
/// as (U dN/dxi^T) J^-1 (jinv: J^-1 per point, column-major): 9 stored values a
/// point instead of dN/dx's 60, and one product for all points' natural gradients.
template <std::size_t NG>
bool trial_inside_cone(const RuleTable<NG>& rule, const Vec60& ue, const double* jinv,
                       const MaterialPoint* committed, const DruckerPrager& dp,
                       const DruckerPrager::Constants& cst) {
  const Eigen::Map<const Mat3x20> u(ue.data());
  const Eigen::Matrix<double, 3, 3 * static_cast<int>(NG)> g = u.lazyProduct(rule.dnt);
  const double mu = cst.shear, lambda = cst.bulk - 2.0 / 3.0 * cst.shear;
  for (std::size_t q = 0; q < NG; ++q) {
    const Eigen::Map<const Eigen::Matrix3d> ji(jinv + 9 * q);
    const Eigen::Matrix3d h =
        g.template middleCols<3>(3 * static_cast<Eigen::Index>(q)).lazyProduct(ji.transpose());
    const MaterialPoint& c = committed[q];
    Voigt de;
    de << h(0, 0), h(1, 1), h(2, 2), h(0, 1) + h(1, 0), h(1, 2) + h(2, 1), h(0, 2) + h(2, 0);
    de -= c.strain;
    const double tr = de[0] + de[1] + de[2];
    Voigt trial = c.stress;
    for (int i = 0; i < 3; ++i) {
      trial[i] += lambda * tr + 2.0 * mu * de[i];
      trial[i + 3] += mu * de[i + 3];
    }
    const YieldValue y = yield_value(trial, dp, cst);
    if (!(y.f < -1e-9 * y.scale)) return false;
  }
  return true;
}

/// fe += B^T sigma w: the nodal force of node a is sigma (tensor) g_a w.
inline void add_point_force(const Mat3x20& g, const Voigt& sigma, double w, Vec60& fe) {
  Eigen::Matrix3d s;
  s << sigma[0], sigma[3], sigma[5], sigma[3], sigma[1], sigma[4], sigma[5], sigma[4], sigma[2];
  Eigen::Map<Mat3x20> f(fe.data());
  f.noalias() += (s * w).lazyProduct(g);
}

/// ke += B^T D B for one point with a general (possibly non-symmetric) tangent
/// d (already multiplied by the quadrature weight). B's sparsity is used: each
/// column of B holds 3 nonzeros, so DB costs 54 and a column of K 180 products
/// per node.
inline void add_point_tangent(const Mat3x20& g, const Tangent& d, Mat60& ke) {
  Eigen::Matrix<double, 6, 60> db;
  for (int b = 0; b < 20; ++b) {
    const double x = g(0, b), y = g(1, b), z = g(2, b);
    db.col(3 * b) = d.col(0) * x + d.col(3) * y + d.col(5) * z;
    db.col(3 * b + 1) = d.col(1) * y + d.col(3) * x + d.col(4) * z;
    db.col(3 * b + 2) = d.col(2) * z + d.col(4) * y + d.col(5) * x;
  }
  for (int c = 0; c < 60; ++c) {
    const double d0 = db(0, c), d1 = db(1, c), d2 = db(2, c), d3 = db(3, c), d4 = db(4, c),
                 d5 = db(5, c);
    double* k = ke.col(c).data();
    for (int a = 0; a < 20; ++a) {
      const double x = g(0, a), y = g(1, a), z = g(2, a);
      k[3 * a] += x * d0 + y * d3 + z * d5;
      k[3 * a + 1] += y * d1 + x * d3 + z * d4;
      k[3 * a + 2] += z * d2 + y * d4 + x * d5;
    }
  }
}

/// ke += sum_q w_q B_q^T De B_q for the points with the isotropic elastic
/// tangent (w_q = 0 for the others), in closed form:
///   K_ab,ij = lambda H_ij(a,b) + mu H_ji(a,b) + mu delta_ij sum_k H_kk(a,b),
///   H_ij(a,b) = sum_q w_q g_ia(q) g_jb(q),
/// six 20x20 products over the points instead of 27 products B^T (D B) of
/// 60x6x60 (about 10x fewer operations).
template <int NG>
inline void add_isotropic_tangent(const Eigen::Matrix<double, NG, 20>& gx,
                                  const Eigen::Matrix<double, NG, 20>& gy,
                                  const Eigen::Matrix<double, NG, 20>& gz,
                                  const Eigen::Matrix<double, NG, 1>& w, double lambda, double mu,
                                  Mat60& ke) {
  using M20 = Eigen::Matrix<double, 20, 20>;
  const Eigen::Matrix<double, NG, 20> wx = w.asDiagonal() * gx, wy = w.asDiagonal() * gy,
                                      wz = w.asDiagonal() * gz;
  const M20 hxx = gx.transpose().lazyProduct(wx), hyy = gy.transpose().lazyProduct(wy),
            hzz = gz.transpose().lazyProduct(wz), hxy = gx.transpose().lazyProduct(wy),
            hyz = gy.transpose().lazyProduct(wz), hxz = gx.transpose().lazyProduct(wz);
  for (int b = 0; b < 20; ++b)
    for (int a = 0; a < 20; ++a) {
      // H_xx, H_yy, H_zz are symmetric in (a, b) up to rounding only (the
      // products g_a (w g_b) and g_b (w g_a) round differently): their upper
      // triangle is used for both halves, so that K_e, and the assembled K_0 and
      // K_lin, are exactly symmetric (SymmetricProduct relies on A = A^T). The
      // mixed terms lambda H_xy(a,b) + mu H_xy(b,a) are symmetric as written.
      const int lo = std::min(a, b), hi = std::max(a, b);
      const double sxx = hxx(lo, hi), syy = hyy(lo, hi), szz = hzz(lo, hi);
      const double tr = mu * (sxx + syy + szz);
      const int r = 3 * a, c = 3 * b;
      ke(r, c) += (lambda + mu) * sxx + tr;
      ke(r + 1, c + 1) += (lambda + mu) * syy + tr;
      ke(r + 2, c + 2) += (lambda + mu) * szz + tr;
      ke(r, c + 1) += lambda * hxy(a, b) + mu * hxy(b, a);
      ke(r + 1, c) += lambda * hxy(b, a) + mu * hxy(a, b);
      ke(r + 1, c + 2) += lambda * hyz(a, b) + mu * hyz(b, a);
      ke(r + 2, c + 1) += lambda * hyz(b, a) + mu * hyz(a, b);
      ke(r, c + 2) += lambda * hxz(a, b) + mu * hxz(b, a);
      ke(r + 2, c) += lambda * hxz(b, a) + mu * hxz(a, b);
    }
}

/// Per-element work: trial states from committed ones, internal force and
/// (optionally) tangent. Templated on the material: no dispatch inside the
/// Gauss loop. With `elastic` the material is not updated and De is used.
/// Points whose tangent is the elastic one (all of a LinearElastic element,
/// the elastic points of a Drucker–Prager element) enter the stiffness through
/// the closed form of add_isotropic_tangent, the others through B^T D B.
/// `geo`: the element's stored dN/dx and det J per point (kGeometryStride
/// values each, from physical_derivatives()), or nullptr to compute them.
template <class Law, std::size_t NG>
void element_kernel(const Law& law, const RuleTable<NG>& rule, const Mat3x20& x, const Vec60& ue,
                    const MaterialPoint* old, MaterialPoint* out, Vec60* fe, Mat60* ke,
                    bool elastic, const double* geo = nullptr) {
  constexpr int kNG = static_cast<int>(NG);
  Mat3x20 dndx;
  Tangent d;
  Eigen::Matrix<double, kNG, 20> gx, gy, gz;
  Eigen::Matrix<double, kNG, 1> wiso;
  bool any_iso = false;
  if (fe) fe->setZero();
  if (ke) ke->setZero();
  // Drucker–Prager: the parameter-only constants once per element, not per point.
  std::conditional_t<std::is_same_v<Law, DruckerPrager>, DruckerPrager::Constants, char> cst{};
  if constexpr (std::is_same_v<Law, DruckerPrager>)
    if (!elastic) cst = law.constants();
  for (std::size_t q = 0; q < NG; ++q) {
    double det;
    if (geo) {
      const double* gq = geo + q * kGeometryStride;
      dndx = Eigen::Map<const Mat3x20>(gq);
      det = gq[60];
    } else {
      det = physical_derivatives(rule.dn[q], x, dndx);
    }
    const double wdet = rule.w[q] * det;
    if (!elastic) {
      if constexpr (std::is_same_v<Law, DruckerPrager>)
        law.update(point_strain(dndx, ue), old[q], out[q], d, cst);
      else
        law.update(point_strain(dndx, ue), old[q], out[q], d);
      if (fe) add_point_force(dndx, out[q].stress, wdet, *fe);
    }
    if (ke) {
      const auto qi = static_cast<Eigen::Index>(q);
      gx.row(qi) = dndx.row(0);
      gy.row(qi) = dndx.row(1);
      gz.row(qi) = dndx.row(2);
      if (elastic || elastic_tangent(law, out[q])) {
        wiso[qi] = wdet;
        any_iso = true;
      } else {
        wiso[qi] = 0.0;
        add_point_tangent(dndx, d * wdet, *ke);
      }
    }
  }
  if (ke && any_iso) {
    const auto [lambda, mu] = lame(law);
    add_isotropic_tangent<kNG>(gx, gy, gz, wiso, lambda, mu, *ke);
  }
}

}  // namespace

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

const SparseMatrix& Model::mass() const {
  if (!mass_ready_) assemble_mass();
  return mass_;
}

void Model::assemble_mass() const {
  detail::zero_like(pattern_, mass_);
  const auto& t = table27();
  double* values = mass_.valuePtr();
  for (const auto& elems : colours_) {
    const auto count = static_cast<std::ptrdiff_t>(elems.size());
#pragma omp parallel for schedule(static) if (count >= kMinParallelElements)
    for (std::ptrdiff_t k = 0; k < count; ++k) {
      const auto e = elems[static_cast<std::size_t>(k)];
      const double rho =
          regions_[static_cast<std::size_t>(mesh_.element_block[static_cast<std::size_t>(e)])]
              .density;
      if (rho == 0.0) continue;
      const Mat3x20 x = element_coords(mesh_, e);
      Eigen::Matrix<double, 20, 20> m = Eigen::Matrix<double, 20, 20>::Zero();
      for (std::size_t q = 0; q < 27; ++q) {
        const double det = Eigen::Matrix3d(t.dn[q].lazyProduct(x.transpose())).determinant();
        m.noalias() += t.n[q] * t.n[q].transpose() * (rho * t.w[q] * det);
      }
      const std::int32_t* sc = scatter_.data() + static_cast<std::size_t>(e) * 400;
      const int* outer = mass_.outerIndexPtr();
      const auto& conn = mesh_.elements[static_cast<std::size_t>(e)];
      for (int b = 0; b < 20; ++b)
        for (int c = 0; c < 3; ++c) {
          const int start = outer[3 * conn[static_cast<std::size_t>(b)] + c] + c;
          for (int a = 0; a < 20; ++a) values[start + sc[20 * b + a]] += m(a, b);
        }
    }
  }
  mass_ready_ = true;
}

const SparseMatrix& Model::elastic_stiffness() {
  if (elastic_ready_) return elastic_;
  detail::zero_like(pattern_, elastic_);
  Eigen::VectorXd dummy;
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  double* values = elastic_.valuePtr();
  for (const auto& elems : colours_) {
    const auto count = static_cast<std::ptrdiff_t>(elems.size());
#pragma omp parallel for schedule(static) if (count >= kMinParallelElements)
    for (std::ptrdiff_t k = 0; k < count; ++k) {
      const auto e = elems[static_cast<std::size_t>(k)];
      const Mat3x20 x = element_coords(mesh_, e);
      const Vec60 ue = Vec60::Zero();
      Mat60 ke;
      const auto& law =
          regions_[static_cast<std::size_t>(mesh_.element_block[static_cast<std::size_t>(e)])]
              .material;
      const MaterialPoint* old = committed_.data() + static_cast<std::size_t>(e) * ng;
      std::visit(
          [&](const auto& l) {
            if (ng == 27)
              element_kernel(l, table27(), x, ue, old, nullptr, nullptr, &ke, true);
            else
              element_kernel(l, table8(), x, ue, old, nullptr, nullptr, &ke, true);
          },
          law);
      scatter_add(ke, e, values);
    }
  }
  elastic_ready_ = true;
  return elastic_;
}

void Model::evaluate(const Eigen::VectorXd& u, Eigen::VectorXd& f_int, SparseMatrix* tangent) {
  materialize_linear_points();
  linear_in_sync_ = false;
  evaluate_elements(colours_, u, f_int, tangent, true);
  note_nonlinear_trial(u);
}

void Model::note_nonlinear_trial(const Eigen::VectorXd& u) {
  trial_evaluated_ = true;
  nl_trial_in_sync_ = false;
  trial_nl_u_ = u;
}

void Model::commit() {
  view_ready_ = false;
  if (trial_evaluated_) {
    // The trial states come from an evaluation at trial_nl_u_ (from the held
    // states, which gives the deferred ones' trial stress): they are the state.
    committed_nl_u_.swap(trial_nl_u_);
    nl_deferred_ = false;
    radii_ready_ = false;
    trial_evaluated_ = false;
  }
  if (!(deferred_ && linear_in_sync_)) {
    committed_ = trial_;
    linear_in_sync_ = true;
    nl_trial_in_sync_ = true;
    return;
  }
  const auto ng = static_cast<std::ptrdiff_t>(gauss_per_element_);
  if (!nl_trial_in_sync_)
    for (const auto e : nonlinear_elements_)
      std::copy_n(trial_.begin() + e * ng, ng, committed_.begin() + e * ng);
  nl_trial_in_sync_ = true;
}

void Model::revert() {
  trial_evaluated_ = false;
  if (!(deferred_ && linear_in_sync_)) {
    trial_ = committed_;
    linear_in_sync_ = true;
    nl_trial_in_sync_ = true;
    return;
  }
  const auto ng = static_cast<std::ptrdiff_t>(gauss_per_element_);
  if (!nl_trial_in_sync_)
    for (const auto e : nonlinear_elements_)
      std::copy_n(committed_.begin() + e * ng, ng, trial_.begin() + e * ng);
  nl_trial_in_sync_ = true;
}

void Model::evaluate_elements(const std::vector<std::vector<std::int32_t>>& colours,
                              const Eigen::VectorXd& u, Eigen::VectorXd& f_int,
                              SparseMatrix* tangent, bool zero_tangent,
                              MaterialPoint* out_points) const {
  const auto ndof = static_cast<Eigen::Index>(dof_count());
  if (u.size() != ndof)
    throw std::invalid_argument(
        fmt::format("Model::evaluate: u has {} entries, expected {}", u.size(), ndof));
  f_int.setZero(ndof);
  double* values = nullptr;
  if (tangent) {
    if (tangent->nonZeros() != pattern_.nonZeros() || tangent->rows() != ndof)
      detail::zero_like(pattern_, *tangent);
    else if (zero_tangent)
      std::fill(tangent->valuePtr(), tangent->valuePtr() + tangent->nonZeros(), 0.0);
    values = tangent->valuePtr();
  }
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  build_geometry_cache();
  for (const auto& elems : colours) {
    const auto count = static_cast<std::ptrdiff_t>(elems.size());
#pragma omp parallel for schedule(static) if (count >= kMinParallelElements)
    for (std::ptrdiff_t k = 0; k < count; ++k) {
      const auto e = elems[static_cast<std::size_t>(k)];
      const auto& conn = mesh_.elements[static_cast<std::size_t>(e)];
      const std::int32_t slot = geometry_slot_[static_cast<std::size_t>(e)];
      const double* geo =
          slot < 0 ? nullptr
                   : geometry_.data() + static_cast<std::size_t>(slot) * ng * kGeometryStride;
      const Mat3x20 x = element_coords(mesh_, e);
      Vec60 ue;
      for (int i = 0; i < 20; ++i)
        ue.segment<3>(3 * i) =
            u.segment<3>(3 * static_cast<Eigen::Index>(conn[static_cast<std::size_t>(i)]));
      Vec60 fe;
      Mat60 ke;
      const auto& law =
          regions_[static_cast<std::size_t>(mesh_.element_block[static_cast<std::size_t>(e)])]
              .material;
      const MaterialPoint* old = committed_.data() + static_cast<std::size_t>(e) * ng;
      MaterialPoint* out =
          (out_points ? out_points : trial_.data()) + static_cast<std::size_t>(e) * ng;
      Mat60* kp = tangent ? &ke : nullptr;
      std::visit(
          [&](const auto& l) {
            if (ng == 27)
              element_kernel(l, table27(), x, ue, old, out, &fe, kp, false, geo);
            else
              element_kernel(l, table8(), x, ue, old, out, &fe, kp, false, geo);
          },
          law);
      for (int i = 0; i < 20; ++i)
        f_int.segment<3>(3 * static_cast<Eigen::Index>(conn[static_cast<std::size_t>(i)])) +=
            fe.segment<3>(3 * i);
      if (kp) scatter_add(ke, e, values);
    }
  }
}

void Model::build_geometry_cache() const {
  if (geometry_ready_) return;
  geometry_ready_ = true;
  const std::size_t ne = mesh_.elements.size();
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  geometry_slot_.assign(ne, -1);
  std::vector<std::int32_t> elems;
  for (std::size_t e = 0; e < ne; ++e)
    if (!continuum::is_linear(
            regions_[static_cast<std::size_t>(mesh_.element_block[e])].material)) {
      geometry_slot_[e] = static_cast<std::int32_t>(elems.size());
      elems.push_back(static_cast<std::int32_t>(e));
    }
  geometry_.assign(elems.size() * ng * kGeometryStride, 0.0);
  gradient_norm_.assign(elems.size() * ng, 0.0);
  inv_jacobian_.assign(elems.size() * ng * 9, 0.0);
  const auto count = static_cast<std::ptrdiff_t>(elems.size());
#pragma omp parallel for schedule(static) if (count >= kMinParallelElements)
  for (std::ptrdiff_t k = 0; k < count; ++k) {
    const Mat3x20 x = element_coords(mesh_, elems[static_cast<std::size_t>(k)]);
    double* g = geometry_.data() + static_cast<std::size_t>(k) * ng * kGeometryStride;
    Mat3x20 dndx;
    for (std::size_t q = 0; q < ng; ++q) {
      Eigen::Matrix3d jinv;
      const double det =
          physical_derivatives(ng == 27 ? table27().dn[q] : table8().dn[q], x, dndx, &jinv);
      std::copy_n(dndx.data(), 60, g + q * kGeometryStride);
      g[q * kGeometryStride + 60] = det;
      std::copy_n(jinv.data(), 9,
                  inv_jacobian_.data() + (static_cast<std::size_t>(k) * ng + q) * 9);
      // ||dN/dx||_2 = sqrt(lambda_max(D D^T)), a little above (the bound's rounding).
      const Eigen::Matrix3d dd = dndx * dndx.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
      eig.computeDirect(dd, Eigen::EigenvaluesOnly);
      gradient_norm_[static_cast<std::size_t>(k) * ng + q] =
          (1.0 + 1e-9) * std::sqrt(std::max(eig.eigenvalues().maxCoeff(), dd.trace() / 3.0));
    }
  }
}

void Model::build_linear_split() {
  if (split_ready_) return;
  std::vector<std::vector<std::int32_t>> lin, nl;
  for (const auto& elems : colours_) {
    lin.emplace_back();
    nl.emplace_back();
    for (const auto e : elems)
      (continuum::is_linear(
           regions_[static_cast<std::size_t>(mesh_.element_block[static_cast<std::size_t>(e)])]
               .material)
           ? lin.back()
           : nl.back())
          .push_back(e);
  }
  for (auto* v : {&lin, &nl})
    v->erase(std::remove_if(v->begin(), v->end(), [](const auto& c) { return c.empty(); }),
             v->end());
  linear_colours_ = std::move(lin);
  nonlinear_colours_ = std::move(nl);
  nonlinear_elements_.clear();
  for (const auto& elems : nonlinear_colours_)
    nonlinear_elements_.insert(nonlinear_elements_.end(), elems.begin(), elems.end());
  std::sort(nonlinear_elements_.begin(), nonlinear_elements_.end());
  // K of the linear elements on the full pattern (the start of every tangent),
  // and compressed for the matrix-vector product of their internal force.
  detail::zero_like(pattern_, linear_k_);
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  double* values = linear_k_.valuePtr();
  for (const auto& elems : linear_colours_) {
    const auto count = static_cast<std::ptrdiff_t>(elems.size());
#pragma omp parallel for schedule(static) if (count >= kMinParallelElements)
    for (std::ptrdiff_t k = 0; k < count; ++k) {
      const auto e = elems[static_cast<std::size_t>(k)];
      const Mat3x20 x = element_coords(mesh_, e);
      const Vec60 ue = Vec60::Zero();
      Mat60 ke;
      const auto& law =
          regions_[static_cast<std::size_t>(mesh_.element_block[static_cast<std::size_t>(e)])]
              .material;
      std::visit(
          [&](const auto& l) {
            if (ng == 27)
              element_kernel(l, table27(), x, ue, nullptr, nullptr, nullptr, &ke, true);
            else
              element_kernel(l, table8(), x, ue, nullptr, nullptr, nullptr, &ke, true);
          },
          law);
      scatter_add(ke, e, values);
    }
  }
  // Drop the columns/rows that only nonlinear elements touch (exact zeros).
  std::vector<std::uint8_t> touched(node_count(), 0);
  for (const auto& elems : linear_colours_)
    for (const auto e : elems)
      for (const auto n : mesh_.elements[static_cast<std::size_t>(e)])
        touched[static_cast<std::size_t>(n)] = 1;
  linear_k_compressed_ = linear_k_;
  linear_k_compressed_.prune([&](Eigen::Index r, Eigen::Index c, double) {
    return touched[static_cast<std::size_t>(r / 3)] && touched[static_cast<std::size_t>(c / 3)];
  });
  split_ready_ = true;
}

const SparseMatrix& Model::linear_stiffness() {
  build_linear_split();
  return linear_k_;
}

const SparseMatrix& Model::linear_stiffness_compressed() {
  build_linear_split();
  return linear_k_compressed_;
}

void Model::evaluate_linear(const Eigen::VectorXd& u, Eigen::VectorXd& f_lin) {
  build_linear_split();
  materialize_linear_points();
  linear_in_sync_ = false;
  evaluate_elements(linear_colours_, u, f_lin, nullptr, true);
}

void Model::evaluate_nonlinear(const Eigen::VectorXd& u, Eigen::VectorXd& f_nl,
                               SparseMatrix* tangent) {
  build_linear_split();
  if (tangent) {
    if (tangent->nonZeros() != linear_k_.nonZeros() || tangent->rows() != linear_k_.rows())
      detail::zero_like(pattern_, *tangent);
    std::copy(linear_k_.valuePtr(), linear_k_.valuePtr() + linear_k_.nonZeros(),
              tangent->valuePtr());
  }
  evaluate_elements(nonlinear_colours_, u, f_nl, tangent, false);
  note_nonlinear_trial(u);
}

void Model::defer_linear_points(const Eigen::VectorXd& u) {
  if (u.size() != static_cast<Eigen::Index>(dof_count()))
    throw std::invalid_argument("Model::defer_linear_points: u must have dof_count() entries");
  build_linear_split();
  deferred_u_ = u;
  deferred_ = !linear_colours_.empty();
}

void Model::materialize_linear_points() const {
  if (!deferred_) return;
  deferred_ = false;
  // The linear elements' states at deferred_u_ from their committed ones
  // (exact for linear elasticity whatever committed state they start from).
  Eigen::VectorXd f;
  evaluate_elements(linear_colours_, deferred_u_, f, nullptr, true);
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  for (const auto& elems : linear_colours_)
    for (const auto e : elems) {
      const std::size_t b = static_cast<std::size_t>(e) * ng;
      std::copy(trial_.begin() + static_cast<std::ptrdiff_t>(b),
                trial_.begin() + static_cast<std::ptrdiff_t>(b + ng),
                committed_.begin() + static_cast<std::ptrdiff_t>(b));
    }
  // Before: the linear elements' trial states equal their committed ones,
  // or (not in sync) some other trial state; now both are the new state.
  linear_in_sync_ = true;
}

const std::vector<MaterialPoint>& Model::material_points() const {
  materialize_linear_points();
  if (!nl_deferred_) return committed_;
  if (!view_ready_) {
    deferred_view_ = committed_;
    deferred_nonlinear_points(deferred_view_);
    view_ready_ = true;
  }
  return deferred_view_;
}

std::vector<MaterialPoint>& Model::material_points_mutable() {
  materialize_linear_points();
  settle_nonlinear_points();
  forget_nonlinear_anchor();
  linear_in_sync_ = false;
  nl_trial_in_sync_ = false;
  return committed_;
}

const std::vector<MaterialPoint>& Model::held_points() const {
  materialize_linear_points();
  return committed_;
}

void Model::restore_held_points(const std::vector<MaterialPoint>& points, const Eigen::VectorXd& at,
                                const Eigen::VectorXd& u) {
  const auto ndof = static_cast<Eigen::Index>(dof_count());
  if (points.size() != committed_.size() || (at.size() != 0 && at.size() != ndof) ||
      u.size() != ndof)
    throw std::invalid_argument(fmt::format(
        "Model::restore_held_points: {} points and displacements of {} and {} entries for a "
        "model of {} points and {} DOFs",
        points.size(), at.size(), u.size(), committed_.size(), ndof));
  materialize_linear_points();
  committed_ = points;
  trial_ = points;
  linear_in_sync_ = true;
  nl_trial_in_sync_ = true;
  forget_nonlinear_anchor();
  committed_nl_u_ = at;
  if (at.size() != 0 && at != u) {
    nl_deferred_ = true;
    nl_deferred_u_ = u;
  }
}

void Model::deferred_nonlinear_points(std::vector<MaterialPoint>& out) const {
  // An evaluation at the deferred displacement from the committed states: every
  // point takes the elastic branch (nonlinear_stays_elastic() held there).
  Eigen::VectorXd f;
  evaluate_elements(nonlinear_colours_, nl_deferred_u_, f, nullptr, false, out.data());
}

void Model::settle_nonlinear_points() {
  if (!nl_deferred_) return;
  std::vector<MaterialPoint> pts = committed_;
  deferred_nonlinear_points(pts);
  const auto ng = static_cast<std::ptrdiff_t>(gauss_per_element_);
  for (const auto e : nonlinear_elements_) {
    std::copy_n(pts.begin() + e * ng, ng, committed_.begin() + e * ng);
    if (!trial_evaluated_) std::copy_n(pts.begin() + e * ng, ng, trial_.begin() + e * ng);
  }
  committed_nl_u_ = nl_deferred_u_;
  nl_deferred_ = false;
  radii_ready_ = false;
  view_ready_ = false;
}

void Model::forget_nonlinear_anchor() {
  committed_nl_u_.resize(0);
  nl_deferred_ = false;
  trial_evaluated_ = false;
  radii_ready_ = false;
  view_ready_ = false;
}

std::vector<DruckerPrager::Constants> Model::drucker_prager_constants() const {
  // Per region once (they take trigonometry); default for other materials.
  std::vector<DruckerPrager::Constants> c(regions_.size());
  for (std::size_t r = 0; r < regions_.size(); ++r)
    if (const auto* dp = std::get_if<DruckerPrager>(&regions_[r].material)) c[r] = dp->constants();
  return c;
}

void Model::build_elastic_radii() const {
  // Drucker–Prager yield function f = sqrt(J2) + eta p - xi c (DruckerPrager::update). For a
  // strain change de from the committed state the stress changes by
  // ds = 2G dev(de) + K tr(de) I, so f changes by at most
  //   sqrt(J2(ds)) + |eta| |dp| <= (sqrt(2) G + sqrt(3) |eta| K) ||de||_F
  // (sqrt(J2) is a seminorm), and ||de||_F <= ||grad du||_F
  // <= ||dN/dx||_2 ||du_e - mean||_F. Half the smallest distance to the cone over
  // that constant is the radius (the other half covers the rounding of the check).
  build_geometry_cache();
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  const auto count = static_cast<std::ptrdiff_t>(nonlinear_elements_.size());
  elastic_radius_.assign(nonlinear_elements_.size(), 0.0);
  const std::vector<DruckerPrager::Constants> region_constants = drucker_prager_constants();
#pragma omp parallel for schedule(static) if (count >= kMinParallelElements)
  for (std::ptrdiff_t k = 0; k < count; ++k) {
    const auto e = static_cast<std::size_t>(nonlinear_elements_[static_cast<std::size_t>(k)]);
    const auto region = static_cast<std::size_t>(mesh_.element_block[e]);
    const auto* dp = std::get_if<DruckerPrager>(&regions_[region].material);
    const std::int32_t slot = geometry_slot_[e];
    if (dp == nullptr || slot < 0) continue;  // radius 0: never provably elastic
    const DruckerPrager::Constants& cst = region_constants[region];
    const double lip = std::sqrt(2.0) * cst.shear + std::sqrt(3.0) * std::abs(cst.eta) * cst.bulk;
    double r = std::numeric_limits<double>::infinity();
    for (std::size_t q = 0; q < ng && r > 0.0; ++q) {
      const YieldValue y = yield_value(committed_[e * ng + q].stress, *dp, cst);
      const double g = gradient_norm_[static_cast<std::size_t>(slot) * ng + q];
      r = y.f < -1e-9 * y.scale && g > 0.0 ? std::min(r, -y.f / (lip * g)) : 0.0;
    }
    elastic_radius_[static_cast<std::size_t>(k)] = std::isfinite(r) ? 0.5 * r : 0.0;
  }
  radii_ready_ = true;
}

bool Model::nonlinear_stays_elastic(const Eigen::VectorXd& u) {
  if (u.size() != static_cast<Eigen::Index>(dof_count()))
    throw std::invalid_argument("Model::nonlinear_stays_elastic: u must have dof_count() entries");
  build_linear_split();
  if (trial_evaluated_ || committed_nl_u_.size() != u.size()) return false;
  if (!radii_ready_) build_elastic_radii();
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  const double* uu = u.data();
  const double* uc = committed_nl_u_.data();
  const auto count = static_cast<std::ptrdiff_t>(nonlinear_elements_.size());
  const std::vector<DruckerPrager::Constants> region_constants = drucker_prager_constants();
  bool ok = true;
#pragma omp parallel for schedule(static) reduction(&& : ok) if (count >= kMinParallelElements)
  for (std::ptrdiff_t k = 0; k < count; ++k) {
    if (!ok) continue;
    const auto e = static_cast<std::size_t>(nonlinear_elements_[static_cast<std::size_t>(k)]);
    const auto& conn = mesh_.elements[e];
    // 1. The bound: the change of the nodal displacements less their mean
    //    (a translation strains nothing) inside the element's radius.
    Vec60 ue, d;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (int a = 0; a < 20; ++a) {
      const auto i = static_cast<std::size_t>(3 * conn[static_cast<std::size_t>(a)]);
      for (int c = 0; c < 3; ++c) {
        const auto ic = i + static_cast<std::size_t>(c);
        ue[3 * a + c] = uu[ic];
        d[3 * a + c] = uu[ic] - uc[ic];
        mean[c] += d[3 * a + c];
      }
    }
    mean /= 20.0;
    double s2 = 0.0;
    for (int a = 0; a < 20; ++a) s2 += (d.segment<3>(3 * a) - mean).squaredNorm();
    // (The rounding of the mean's removal: a relative 1e-12 of the translation.)
    if (std::sqrt(s2) + 1e-12 * mean.norm() < elastic_radius_[static_cast<std::size_t>(k)])
      continue;
    // 2. Else the trial stress of each point from its committed state (as
    //    DruckerPrager::update forms it), strictly inside the cone.
    const auto region = static_cast<std::size_t>(mesh_.element_block[e]);
    const auto* dp = std::get_if<DruckerPrager>(&regions_[region].material);
    const std::int32_t slot = geometry_slot_[e];
    if (dp == nullptr || slot < 0) {
      ok = false;
      continue;
    }
    const DruckerPrager::Constants& cst = region_constants[region];
    const double* jinv = inv_jacobian_.data() + static_cast<std::size_t>(slot) * ng * 9;
    const MaterialPoint* c = committed_.data() + e * ng;
    ok = ng == 27 ? trial_inside_cone(table27(), ue, jinv, c, *dp, cst)
                  : trial_inside_cone(table8(), ue, jinv, c, *dp, cst);
  }
  return ok;
}

void Model::defer_nonlinear_points(const Eigen::VectorXd& u) {
  if (u.size() != static_cast<Eigen::Index>(dof_count()))
    throw std::invalid_argument("Model::defer_nonlinear_points: u must have dof_count() entries");
  if (trial_evaluated_ || committed_nl_u_.size() != u.size())
    throw std::logic_error(
        "Model::defer_nonlinear_points: a trial state is pending or the committed states' "
        "displacement is unknown (commit or revert an evaluation first)");
  nl_deferred_ = true;
  nl_deferred_u_ = u;
  view_ready_ = false;
}

void Model::reset_strains_keep_stress() {
  materialize_linear_points();
  settle_nonlinear_points();
  forget_nonlinear_anchor();
  for (auto* v : {&committed_, &trial_})
    for (auto& p : *v) {
      p.strain.setZero();
      p.plastic_strain.setZero();
      p.eq_plastic_strain = 0.0;
      p.mode = YieldMode::Elastic;
    }
}

void Model::set_initial_stress(const Voigt& stress, int block) {
  materialize_linear_points();
  settle_nonlinear_points();
  forget_nonlinear_anchor();
  const std::size_t ng = static_cast<std::size_t>(gauss_per_element_);
  for (std::size_t e = 0; e < mesh_.elements.size(); ++e) {
    if (block >= 0 && mesh_.element_block[e] != block) continue;
    for (std::size_t q = 0; q < ng; ++q) {
      MaterialPoint& p = committed_[e * ng + q];
      p = MaterialPoint{};
      p.stress = stress;
      trial_[e * ng + q] = p;
    }
  }
}

// ---- boundary conditions -----------------------------------------------------

void Model::fix(std::int32_t node, int component, double value) {
  if (node < 0 || static_cast<std::size_t>(node) >= node_count())
    throw std::invalid_argument(
        fmt::format("Model::fix: node {} outside the {} mesh nodes", node, node_count()));
  if (component < 0 || component > 2)
    throw std::invalid_argument(
        fmt::format("Model::fix: component must be 0 (x), 1 (y) or 2 (z), got {}", component));
  if (!std::isfinite(value))
    throw std::invalid_argument(fmt::format("Model::fix: non-finite value for node {}", node));
  const auto dof = static_cast<std::size_t>(3 * node + component);
  constrained_[dof] = 1;
  prescribed_[static_cast<Eigen::Index>(dof)] = value;
}

void Model::fix_node_set(const std::string& set, std::array<bool, 3> components) {
  fix_nodes(node_set(set), components);
}

void Model::fix_nodes(std::span<const std::int32_t> nodes, std::array<bool, 3> components) {
  for (auto n : nodes)
    for (int c = 0; c < 3; ++c)
      if (components[static_cast<std::size_t>(c)]) fix(n, c, 0.0);
}

void Model::clear_constraints() {
  std::fill(constrained_.begin(), constrained_.end(), 0);
  prescribed_.setZero();
}

const std::vector<FaceRef>& Model::face_set(const std::string& name) const {
  const auto it = mesh_.face_sets.find(name);
  if (it == mesh_.face_sets.end()) {
    std::string names;
    for (const auto& [k, v] : mesh_.face_sets) names += (names.empty() ? "" : ", ") + k;
    throw std::invalid_argument(
        fmt::format("Model: no face set '{}' in the mesh (it has: {})", name, names));
  }
  return it->second;
}

const std::vector<std::int32_t>& Model::node_set(const std::string& name) const {
  const auto it = mesh_.node_sets.find(name);
  if (it == mesh_.node_sets.end()) {
    std::string names;
    for (const auto& [k, v] : mesh_.node_sets) names += (names.empty() ? "" : ", ") + k;
    throw std::invalid_argument(
        fmt::format("Model: no node set '{}' in the mesh (it has: {})", name, names));
  }
  return it->second;
}

// ---- loads -----------------------------------------------------------------------

void Model::add_gravity(const Eigen::Vector3d& g, Eigen::VectorXd& f) const {
  if (f.size() != static_cast<Eigen::Index>(dof_count()))
    throw std::invalid_argument("Model::add_gravity: f must have dof_count() entries");
  const auto& t = table27();
  for (std::size_t e = 0; e < mesh_.elements.size(); ++e) {
    const double rho = regions_[static_cast<std::size_t>(mesh_.element_block[e])].density;
    if (rho == 0.0) continue;
    const Mat3x20 x = element_coords(mesh_, static_cast<std::int32_t>(e));
    Eigen::Matrix<double, 20, 1> w = Eigen::Matrix<double, 20, 1>::Zero();
    for (std::size_t q = 0; q < 27; ++q)
      w += t.n[q] *
           (rho * t.w[q] * Eigen::Matrix3d(t.dn[q].lazyProduct(x.transpose())).determinant());
    for (int i = 0; i < 20; ++i)
      f.segment<3>(3 * static_cast<Eigen::Index>(mesh_.elements[e][static_cast<std::size_t>(i)])) +=
          w[i] * g;
  }
}

template <class Visitor>
void Model::for_each_face_gauss_point(std::span<const FaceRef> faces, Visitor&& visit) const {
  constexpr double kS5 = 0.77459666924148337704;
  constexpr std::array<double, 3> gx{-kS5, 0.0, kS5}, gw{5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};
  for (const FaceRef& fr : faces) {
    if (fr.element < 0 || static_cast<std::size_t>(fr.element) >= mesh_.elements.size() ||
        fr.face < 0 || fr.face > 5)
      throw std::invalid_argument(fmt::format(
          "Model: face (element {}, local face {}) is out of range", fr.element, fr.face));
    const auto& conn = mesh_.elements[static_cast<std::size_t>(fr.element)];
    std::array<std::int32_t, 8> nodes{};
    Eigen::Matrix<double, 3, 8> x;
    for (int i = 0; i < 8; ++i) {
      nodes[static_cast<std::size_t>(i)] = conn[static_cast<std::size_t>(
          kHex20FaceNodes[static_cast<std::size_t>(fr.face)][static_cast<std::size_t>(i)])];
      x.col(i) = mesh_.nodes[static_cast<std::size_t>(nodes[static_cast<std::size_t>(i)])];
    }
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) {
        const auto n =
            quad8::shape(gx[static_cast<std::size_t>(a)], gx[static_cast<std::size_t>(b)]);
        const auto d = quad8::shape_derivatives(gx[static_cast<std::size_t>(a)],
                                                gx[static_cast<std::size_t>(b)]);
        Eigen::Vector3d xs = Eigen::Vector3d::Zero(), xt = Eigen::Vector3d::Zero();
        for (int i = 0; i < 8; ++i) {
          xs += d[0][static_cast<std::size_t>(i)] * x.col(i);
          xt += d[1][static_cast<std::size_t>(i)] * x.col(i);
        }
        const Eigen::Vector3d normal_da =
            xs.cross(xt) * (gw[static_cast<std::size_t>(a)] * gw[static_cast<std::size_t>(b)]);
        visit(nodes, n, normal_da);
      }
  }
}

void Model::add_face_pressure(std::span<const FaceRef> faces, double p, Eigen::VectorXd& f) const {
  if (f.size() != static_cast<Eigen::Index>(dof_count()))
    throw std::invalid_argument("Model::add_face_pressure: f must have dof_count() entries");
  for_each_face_gauss_point(
      faces, [&](const auto& nodes, const auto& n, const Eigen::Vector3d& nda) {
        for (int i = 0; i < 8; ++i)
          f.segment<3>(3 * static_cast<Eigen::Index>(nodes[static_cast<std::size_t>(i)])) -=
              p * n[static_cast<std::size_t>(i)] * nda;
      });
}

void Model::add_face_traction(std::span<const FaceRef> faces, const Eigen::Vector3d& t,
                              Eigen::VectorXd& f) const {
  if (f.size() != static_cast<Eigen::Index>(dof_count()))
    throw std::invalid_argument("Model::add_face_traction: f must have dof_count() entries");
  for_each_face_gauss_point(
      faces, [&](const auto& nodes, const auto& n, const Eigen::Vector3d& nda) {
        const double da = nda.norm();
        for (int i = 0; i < 8; ++i)
          f.segment<3>(3 * static_cast<Eigen::Index>(nodes[static_cast<std::size_t>(i)])) +=
              n[static_cast<std::size_t>(i)] * da * t;
      });
}

double Model::face_area(std::span<const FaceRef> faces) const {
  double area = 0.0;
  for_each_face_gauss_point(
      faces, [&](const auto&, const auto&, const Eigen::Vector3d& nda) { area += nda.norm(); });
  return area;
}

// ---- output ------------------------------------------------------------------------

std::vector<Eigen::Vector3d> Model::gauss_point_positions() const {
  std::vector<Eigen::Vector3d> out;
  out.reserve(committed_.size());
  for (std::size_t e = 0; e < mesh_.elements.size(); ++e) {
    const Mat3x20 x = element_coords(mesh_, static_cast<std::int32_t>(e));
    if (gauss_per_element_ == 27)
      for (const auto& n : table27().n) out.emplace_back(x * n);
    else
      for (const auto& n : table8().n) out.emplace_back(x * n);
  }
  return out;
}

std::vector<double> Model::gauss_point_volumes() const {
  std::vector<double> out;
  out.reserve(committed_.size());
  auto add = [&](const auto& rule, const Mat3x20& x) {
    for (std::size_t q = 0; q < rule.w.size(); ++q)
      out.push_back(rule.w[q] *
                    std::abs(Eigen::Matrix3d(rule.dn[q].lazyProduct(x.transpose())).determinant()));
  };
  for (std::size_t e = 0; e < mesh_.elements.size(); ++e) {
    const Mat3x20 x = element_coords(mesh_, static_cast<std::int32_t>(e));
    if (gauss_per_element_ == 27)
      add(table27(), x);
    else
      add(table8(), x);
  }
  return out;
}

namespace {
/// Recovery operator R (20 x NG): nodal values = R * Gauss values. 3x3x3: the
/// least-squares fit in the hex20 space; 2x2x2: trilinear extrapolation to the
/// corners, mid-edges as the mean of their corners.
Eigen::MatrixXd recovery_operator(int ng) {
  if (ng == 27) {
    Eigen::Matrix<double, 27, 20> n;
    for (int q = 0; q < 27; ++q) n.row(q) = table27().n[static_cast<std::size_t>(q)].transpose();
    return (n.transpose() * n).ldlt().solve(n.transpose());
  }
  Eigen::Matrix<double, 8, 8> n;
  for (int q = 0; q < 8; ++q) {
    const auto& g = hex20::kGauss2[static_cast<std::size_t>(q)];
    for (int i = 0; i < 8; ++i) {
      const auto& c = hex20::kNodeCoords[static_cast<std::size_t>(i)];
      n(q, i) = 0.125 * (1 + c[0] * g.xi) * (1 + c[1] * g.eta) * (1 + c[2] * g.zeta);
    }
  }
  const Eigen::Matrix<double, 8, 8> corner = n.inverse();
  Eigen::MatrixXd r(20, 8);
  r.topRows(8) = corner;
  constexpr std::array<std::array<int, 2>, 12> edges{{{0, 1},
                                                      {1, 2},
                                                      {2, 3},
                                                      {3, 0},
                                                      {4, 5},
                                                      {5, 6},
                                                      {6, 7},
                                                      {7, 4},
                                                      {0, 4},
                                                      {1, 5},
                                                      {2, 6},
                                                      {3, 7}}};
  for (int k = 0; k < 12; ++k)
    r.row(8 + k) = 0.5 * (corner.row(edges[static_cast<std::size_t>(k)][0]) +
                          corner.row(edges[static_cast<std::size_t>(k)][1]));
  return r;
}

template <class T, class Get>
std::vector<T> recover(const Mesh& mesh, const std::vector<MaterialPoint>& pts, int ng, Get get,
                       T zero) {
  const Eigen::MatrixXd r = recovery_operator(ng);
  std::vector<T> sum(mesh.nodes.size(), zero);
  std::vector<int> count(mesh.nodes.size(), 0);
  for (std::size_t e = 0; e < mesh.elements.size(); ++e)
    for (int i = 0; i < 20; ++i) {
      T v = zero;
      for (int q = 0; q < ng; ++q)
        v += r(i, q) * get(pts[e * static_cast<std::size_t>(ng) + static_cast<std::size_t>(q)]);
      const auto n = static_cast<std::size_t>(mesh.elements[e][static_cast<std::size_t>(i)]);
      sum[n] += v;
      ++count[n];
    }
  for (std::size_t n = 0; n < sum.size(); ++n)
    if (count[n] > 0) sum[n] /= static_cast<double>(count[n]);
  return sum;
}
}  // namespace

std::vector<Voigt> Model::nodal_stress() const {
  return recover<Voigt>(
      mesh_, material_points(), gauss_per_element_, [](const MaterialPoint& p) { return p.stress; },
      Voigt::Zero());
}

std::vector<double> Model::nodal_eq_plastic_strain() const {
  return recover<double>(
      mesh_, material_points(), gauss_per_element_,
      [](const MaterialPoint& p) { return p.eq_plastic_strain; }, 0.0);
}

std::optional<std::pair<std::int32_t, Eigen::Vector3d>> Model::locate(
    const Eigen::Vector3d& p) const {
  for (std::size_t e = 0; e < mesh_.elements.size(); ++e) {
    const Mat3x20 x = element_coords(mesh_, static_cast<std::int32_t>(e));
    const Eigen::Vector3d lo = x.rowwise().minCoeff(), hi = x.rowwise().maxCoeff();
    const double size = (hi - lo).maxCoeff();
    const double tol = 1e-9 * size;
    if ((p.array() < lo.array() - tol).any() || (p.array() > hi.array() + tol).any()) continue;
    Eigen::Vector3d xi = Eigen::Vector3d::Zero();
    bool ok = false;
    for (int it = 0; it < 30; ++it) {
      const auto n = hex20::shape(xi[0], xi[1], xi[2]);
      const auto d = hex20::shape_derivatives(xi[0], xi[1], xi[2]);
      Eigen::Vector3d r = -p;
      Eigen::Matrix3d j = Eigen::Matrix3d::Zero();  // dx/dxi
      for (int i = 0; i < 20; ++i) {
        r += n[static_cast<std::size_t>(i)] * x.col(i);
        for (int k = 0; k < 3; ++k)
          j.col(k) += d[static_cast<std::size_t>(k)][static_cast<std::size_t>(i)] * x.col(i);
      }
      if (r.norm() <= 1e-12 * size) {
        ok = true;
        break;
      }
      xi -= j.lu().solve(r);
      if (xi.cwiseAbs().maxCoeff() > 3.0) break;  // diverging: not in this element
    }
    if (ok && xi.cwiseAbs().maxCoeff() <= 1.0 + 1e-8)
      return std::make_pair(static_cast<std::int32_t>(e), xi);
  }
  return std::nullopt;
}

Probe Model::probe(const Eigen::Vector3d& x, const Eigen::VectorXd& u) const {
  const auto loc = locate(x);
  if (!loc)
    throw std::invalid_argument(
        fmt::format("Model::probe: point ({}, {}, {}) m lies outside the mesh", x[0], x[1], x[2]));
  if (u.size() != static_cast<Eigen::Index>(dof_count()))
    throw std::invalid_argument("Model::probe: u must have dof_count() entries");
  Probe pr;
  pr.element = loc->first;
  pr.natural = loc->second;
  const auto n = hex20::shape(pr.natural[0], pr.natural[1], pr.natural[2]);
  const auto stress = nodal_stress();
  pr.displacement.setZero();
  pr.stress.setZero();
  const auto& conn = mesh_.elements[static_cast<std::size_t>(pr.element)];
  for (int i = 0; i < 20; ++i) {
    const auto nd = conn[static_cast<std::size_t>(i)];
    pr.displacement +=
        n[static_cast<std::size_t>(i)] * u.segment<3>(3 * static_cast<Eigen::Index>(nd));
    pr.stress += n[static_cast<std::size_t>(i)] * stress[static_cast<std::size_t>(nd)];
  }
  return pr;
}

}  // namespace trackbed::continuum
