// Model boundary conditions and loads: fixed DOFs, node/face sets, gravity, face loads, area.
#include "trackbed/continuum/model.hpp"

#include "trackbed/continuum/quad8.hpp"

#include "model_internal.hpp"

#include <fmt/format.h>
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace trackbed::continuum {

using model_detail::element_coords;
using model_detail::Mat3x20;
using model_detail::table27;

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

}  // namespace trackbed::continuum
