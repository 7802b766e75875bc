// Model output: Gauss-point positions/volumes, nodal recovery, point location and probes.
#include "trackbed/continuum/model.hpp"

#include "trackbed/continuum/hex20.hpp"

#include "model_internal.hpp"

#include <fmt/format.h>
#include <Eigen/Dense>

#include <array>
#include <cmath>
#include <stdexcept>

namespace trackbed::continuum {

using model_detail::element_coords;
using model_detail::Mat3x20;
using model_detail::table27;
using model_detail::table8;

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
