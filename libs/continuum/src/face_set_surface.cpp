#include "trackbed/continuum/face_set_surface.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>
#include <unordered_map>

namespace trackbed::continuum {

FaceSetSurface::FaceSetSurface(Newmark& solver, const std::string& face_set)
    : FaceSetSurface(solver, solver.model().face_set(face_set)) {}

FaceSetSurface::FaceSetSurface(Newmark& solver, std::vector<FaceRef> faces) : solver_(solver) {
  if (faces.empty()) throw std::invalid_argument("FaceSetSurface: the face set is empty");
  const Mesh& mesh = solver.model().mesh();
  std::unordered_map<std::int32_t, std::int32_t> local;
  for (const FaceRef& f : faces) {
    if (f.element < 0 || static_cast<std::size_t>(f.element) >= mesh.elements.size() ||
        f.face < 0 || f.face > 5)
      throw std::invalid_argument(fmt::format(
          "FaceSetSurface: face (element {}, local face {}) out of range", f.element, f.face));
    SurfaceFace sf;
    sf.element = f.element;
    sf.local_face = f.face;
    for (int i = 0; i < 8; ++i) {
      const auto node = mesh.elements[static_cast<std::size_t>(f.element)][static_cast<std::size_t>(
          kHex20FaceNodes[static_cast<std::size_t>(f.face)][static_cast<std::size_t>(i)])];
      auto [it, inserted] = local.try_emplace(node, static_cast<std::int32_t>(nodes_.size()));
      if (inserted) nodes_.push_back(node);
      sf.nodes[static_cast<std::size_t>(i)] = it->second;
    }
    faces_.push_back(sf);
  }
  last_.assign(nodes_.size(), Eigen::Vector3d::Zero());
}

void FaceSetSurface::reference_positions(std::span<Eigen::Vector3d> out) const {
  if (out.size() != nodes_.size())
    throw std::invalid_argument(
        "FaceSetSurface::reference_positions: out must have node_count() entries");
  const Mesh& mesh = solver_.model().mesh();
  for (std::size_t i = 0; i < nodes_.size(); ++i)
    out[i] = mesh.nodes[static_cast<std::size_t>(nodes_[i])];
}

void FaceSetSurface::displacements(std::span<Eigen::Vector3d> out) const {
  if (out.size() != nodes_.size())
    throw std::invalid_argument(
        "FaceSetSurface::displacements: out must have node_count() entries");
  const auto& u = solver_.displacement();
  for (std::size_t i = 0; i < nodes_.size(); ++i)
    out[i] = u.segment<3>(3 * static_cast<Eigen::Index>(nodes_[i]));
}

void FaceSetSurface::velocities(std::span<Eigen::Vector3d> out) const {
  if (out.size() != nodes_.size())
    throw std::invalid_argument("FaceSetSurface::velocities: out must have node_count() entries");
  const auto& v = solver_.velocity();
  for (std::size_t i = 0; i < nodes_.size(); ++i)
    out[i] = v.segment<3>(3 * static_cast<Eigen::Index>(nodes_[i]));
}

void FaceSetSurface::set_nodal_forces(std::span<const Eigen::Vector3d> force) {
  if (force.size() != nodes_.size())
    throw std::invalid_argument(
        fmt::format("FaceSetSurface::set_nodal_forces: {} forces for {} surface nodes",
                    force.size(), nodes_.size()));
  Eigen::VectorXd& f = solver_.extra_force();
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    auto seg = f.segment<3>(3 * static_cast<Eigen::Index>(nodes_[i]));
    seg += force[i] - last_[i];
    last_[i] = force[i];
  }
}

void FaceSetSurface::restore_nodal_forces(std::span<const Eigen::Vector3d> force) {
  if (force.size() != nodes_.size())
    throw std::invalid_argument(
        fmt::format("FaceSetSurface::restore_nodal_forces: {} forces for {} surface nodes",
                    force.size(), nodes_.size()));
  last_.assign(force.begin(), force.end());
}

}  // namespace trackbed::continuum
