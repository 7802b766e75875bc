#pragma once
// Test stand-in for the FE side: a structured nx x ny patch of 8-node faces
// over a height field z = h(x, y), with settable nodal displacements and
// velocities and a record of the nodal forces handed to it. It implements
// continuum::CoupledSurface exactly as an FE face set would (shared nodes,
// counter-clockwise corners seen from above, mid-sides of edges 0-1, 1-2, 2-3, 3-0).

#include <Eigen/Core>

#include <functional>
#include <map>
#include <span>
#include <utility>
#include <vector>

#include "trackbed/continuum/coupled_surface.hpp"

namespace trackbed::coupling::testing {

class PlateSurface final : public continuum::CoupledSurface {
 public:
  using Height = std::function<double(double, double)>;

  /// Faces of size (lx/nx) x (ly/ny) over [x0, x0+lx] x [y0, y0+ly].
  PlateSurface(
      int nx, int ny, double x0, double y0, double lx, double ly,
      const Height& h = [](double, double) { return 0.0; }) {
    // Node lattice at half spacing; a node exists unless both half indices are odd.
    std::map<std::pair<int, int>, std::int32_t> id;
    auto node = [&](int i, int j) {
      const auto key = std::make_pair(i, j);
      const auto it = id.find(key);
      if (it != id.end()) return it->second;
      const double x = x0 + lx * i / (2.0 * nx), y = y0 + ly * j / (2.0 * ny);
      ref_.emplace_back(x, y, h(x, y));
      const auto k = static_cast<std::int32_t>(ref_.size() - 1);
      id.emplace(key, k);
      return k;
    };
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        const int a = 2 * i, b = 2 * j;
        continuum::SurfaceFace f;
        f.nodes = {node(a, b),     node(a + 2, b),     node(a + 2, b + 2), node(a, b + 2),
                   node(a + 1, b), node(a + 2, b + 1), node(a + 1, b + 2), node(a, b + 1)};
        f.element = j * nx + i;
        f.local_face = 1;
        faces_.push_back(f);
      }
    }
    u_.assign(ref_.size(), Eigen::Vector3d::Zero());
    v_.assign(ref_.size(), Eigen::Vector3d::Zero());
    f_.assign(ref_.size(), Eigen::Vector3d::Zero());
    mesh_nodes_.resize(ref_.size());
    for (std::size_t i = 0; i < ref_.size(); ++i) mesh_nodes_[i] = static_cast<std::int32_t>(i);
  }

  [[nodiscard]] std::span<const continuum::SurfaceFace> faces() const override { return faces_; }
  [[nodiscard]] std::size_t node_count() const override { return ref_.size(); }
  [[nodiscard]] std::span<const std::int32_t> mesh_nodes() const override { return mesh_nodes_; }
  void reference_positions(std::span<Eigen::Vector3d> out) const override {
    std::copy(ref_.begin(), ref_.end(), out.begin());
  }
  void displacements(std::span<Eigen::Vector3d> out) const override {
    std::copy(u_.begin(), u_.end(), out.begin());
  }
  void velocities(std::span<Eigen::Vector3d> out) const override {
    std::copy(v_.begin(), v_.end(), out.begin());
  }
  void set_nodal_forces(std::span<const Eigen::Vector3d> force) override {
    f_.assign(force.begin(), force.end());
    ++hand_offs_;
  }

  std::vector<Eigen::Vector3d>& u() { return u_; }
  std::vector<Eigen::Vector3d>& v() { return v_; }
  [[nodiscard]] const std::vector<Eigen::Vector3d>& forces() const { return f_; }
  [[nodiscard]] const std::vector<Eigen::Vector3d>& ref() const { return ref_; }
  [[nodiscard]] int hand_offs() const { return hand_offs_; }

 private:
  std::vector<continuum::SurfaceFace> faces_;
  std::vector<Eigen::Vector3d> ref_, u_, v_, f_;
  std::vector<std::int32_t> mesh_nodes_;
  int hand_offs_ = 0;
};

}  // namespace trackbed::coupling::testing
