// FeSurfaceBoundary's faces: construction, face geometry and boxes, their motion between FE states.
#include "trackbed/coupling/fe_surface_boundary.hpp"

#include <fmt/format.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <stdexcept>

#include "quad8_newton.hpp"

namespace trackbed::coupling {

FeSurfaceBoundary::FeSurfaceBoundary(continuum::CoupledSurface& surface,
                                     FeSurfaceBoundaryOptions options)
    : surface_(surface), options_(std::move(options)) {
  const auto faces = surface_.faces();
  const std::size_t n = surface_.node_count();
  if (faces.empty() || n == 0) {
    throw std::invalid_argument(
        "FeSurfaceBoundary: the coupled surface has no faces; pass a non-empty face set");
  }
  if (options_.margin < 0.0 || options_.cell_size < 0.0) {
    throw std::invalid_argument(fmt::format(
        "FeSurfaceBoundary: margin ({}) and cell_size ({}) must be >= 0 (0 = automatic)",
        options_.margin, options_.cell_size));
  }
  faces_.assign(faces.begin(), faces.end());
  for (std::size_t f = 0; f < faces_.size(); ++f) {
    for (const auto node : faces_[f].nodes) {
      if (node < 0 || static_cast<std::size_t>(node) >= n) {
        throw std::invalid_argument(fmt::format(
            "FeSurfaceBoundary: face {} refers to surface node {}, but the surface has {} nodes", f,
            node, n));
      }
    }
  }
  reference_.resize(n);
  u_prev_.resize(n);
  u_cur_.resize(n);
  v_cur_.resize(n);
  surface_.reference_positions(reference_);
  surface_.displacements(u_cur_);
  surface_.velocities(v_cur_);
  u_prev_ = u_cur_;
  v_prev_ = v_cur_;
  t_prev_ = t_cur_ = options_.initial_time;
  x_.resize(n);
  v_ = v_cur_;
  for (std::size_t i = 0; i < n; ++i) x_[i] = reference_[i] + u_cur_[i];
  impulse_.assign(n, Eigen::Vector3d::Zero());
  handed_.assign(n, Eigen::Vector3d::Zero());
  step_nodal_.assign(n, Eigen::Vector3d::Zero());
  average_.assign(n, Eigen::Vector3d::Zero());

  margin_ = options_.margin;
  if (margin_ == 0.0) {
    double sum = 0.0;
    for (const auto& face : faces_) {
      sum += std::max((x_[face.nodes[2]] - x_[face.nodes[0]]).norm(),
                      (x_[face.nodes[3]] - x_[face.nodes[1]]).norm());
    }
    margin_ = 0.05 * sum / static_cast<double>(faces_.size());
  }
  update_face_boxes();
}

void FeSurfaceBoundary::update_face_boxes() {
  boxes_checked_ = false;
  // x(s,t) = bilinear map of the corners + sum_m N_m(s,t) d_m, with d_m the
  // offset of mid-side m from its edge's chord midpoint (the serendipity quad
  // reproduces bilinear fields). The bilinear part lies in the corners' box and
  // 0 <= N_m <= 1 in the face, so box(corners) + sum |d_m| bounds the surface.
  box_min_.resize(faces_.size());
  box_max_.resize(faces_.size());
  face_normal_.resize(faces_.size());
  face_slack_.resize(faces_.size());
  edge_normal_.resize(4 * faces_.size());
  face_poly_.resize(faces_.size());
  for (std::size_t f = 0; f < faces_.size(); ++f) {
    const auto& nd = faces_[f].nodes;
    Quad8Nodes xn;
    for (int m = 0; m < 8; ++m) xn[m] = x_[nd[m]];
    face_poly_[f] = quad8_polynomial(xn);
    Eigen::Vector3d lo = x_[nd[0]], hi = x_[nd[0]];
    for (int k = 1; k < 4; ++k) {
      lo = lo.cwiseMin(x_[nd[k]]);
      hi = hi.cwiseMax(x_[nd[k]]);
    }
    double bulge = 0.0;
    for (int m = 4; m < 8; ++m) {
      bulge += (x_[nd[m]] - 0.5 * (x_[nd[m - 4]] + x_[nd[(m - 3) % 4]])).norm();
    }
    box_min_[f] = lo.array() - bulge;
    box_max_[f] = hi.array() + bulge;
    face_normal_[f] = (x_[nd[2]] - x_[nd[0]]).cross(x_[nd[3]] - x_[nd[1]]);
    // Unit in-plane inward normals of the corner quad's edges, for the screen
    // in contacts_of_sphere: side = n_e . (c - x_e).
    const Eigen::Vector3d nf = face_normal_[f];
    for (int e = 0; e < 4; ++e) {
      const Eigen::Vector3d ab = x_[nd[(e + 1) % 4]] - x_[nd[e]];
      edge_normal_[4 * f + static_cast<std::size_t>(e)] = nf.cross(ab) / (nf.norm() * ab.norm());
    }
    face_slack_[f] =
        bulge + 0.05 * std::max((x_[nd[2]] - x_[nd[0]]).norm(), (x_[nd[3]] - x_[nd[1]]).norm());
  }
}

void FeSurfaceBoundary::begin_step(double time, double dt) {
  dt_ = dt;
  std::fill(step_nodal_.begin(), step_nodal_.end(), Eigen::Vector3d::Zero());
  step_force_.setZero();
  step_moment_.setZero();
  const std::size_t n = x_.size();
  const double span = t_cur_ - t_prev_;
  if (options_.motion != FaceMotion::Interpolated) {
    const double tau = time - t_cur_;
    if (tau < -1e-9 * std::max(span, dt)) {
      throw std::invalid_argument(fmt::format(
          "FeSurfaceBoundary::begin_step: DEM time {} s lies before the current FE state "
          "({} s); with FaceMotion::Held, Predicted or Extrapolated the DEM runs ahead of the FE",
          time, t_cur_));
    }
    if (options_.motion == FaceMotion::Extrapolated) {
      const double rate = span > 0.0 ? 1.0 / span : 0.0;  // mean velocity of the last FE step
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d w = rate * (u_cur_[i] - u_prev_[i]);
        x_[i] = reference_[i] + u_cur_[i] + tau * w;
        v_[i] = w;
      }
    } else if (options_.motion == FaceMotion::Held) {
      // Held faces change only when an FE state is read: the 40 DEM steps of
      // a window reuse the geometry (and the face boxes) of the first.
      if (!held_geometry_) {
        for (std::size_t i = 0; i < n; ++i) {
          x_[i] = reference_[i] + u_cur_[i];
          v_[i].setZero();
        }
        update_face_boxes();
        held_geometry_ = true;
      }
    } else {
      const double acc = span > 0.0 ? 1.0 / span : 0.0;  // finite-difference acceleration
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d a = acc * (v_cur_[i] - v_prev_[i]);
        x_[i] = reference_[i] + u_cur_[i] + tau * (v_cur_[i] + (0.5 * tau) * a);
        v_[i] = v_cur_[i] + tau * a;
      }
    }
  } else if (span > 0.0) {
    const double theta = (time - t_prev_) / span;
    if (theta < -1e-9) {
      throw std::invalid_argument(fmt::format(
          "FeSurfaceBoundary::begin_step: DEM time {} s lies before the previous FE state "
          "({} s); the DEM may not run behind the FE interval [{}, {}] s",
          time, t_prev_, t_prev_, t_cur_));
    }
    if (theta <= 1.0 + 1e-9) {
      const double th = std::clamp(theta, 0.0, 1.0);  // rounding of the summed sub-steps only
      for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d du = u_cur_[i] - u_prev_[i];
        x_[i] = reference_[i] + u_prev_[i] + th * du;
        v_[i] = du / span;
      }
    } else {  // beyond the current FE state: held
      for (std::size_t i = 0; i < n; ++i) {
        x_[i] = reference_[i] + u_cur_[i];
        v_[i] = v_cur_[i];
      }
    }
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      x_[i] = reference_[i] + u_cur_[i];
      v_[i] = v_cur_[i];
    }
  }
  if (options_.motion != FaceMotion::Held) update_face_boxes();
  if (grid_valid_ && !boxes_checked_) {
    // Rebuild when a face left its built box grown by the margin (once per
    // set of boxes: held faces keep theirs for the window).
    boxes_checked_ = true;
    for (std::size_t f = 0; f < faces_.size() && grid_valid_; ++f) {
      const Eigen::Vector3d lo = built_min_[f].array() - margin_;
      const Eigen::Vector3d hi = built_max_[f].array() + margin_;
      if ((box_min_[f].array() < lo.array()).any() || (box_max_[f].array() > hi.array()).any()) {
        grid_valid_ = false;
      }
    }
  }
}

void FeSurfaceBoundary::end_step(double /*time*/, double dt) { window_ += dt; }

void FeSurfaceBoundary::read_fe_state(double time) {
  if (!(time > t_cur_)) {
    throw std::invalid_argument(fmt::format(
        "FeSurfaceBoundary::read_fe_state: FE time {} s must be later than the current FE "
        "state's {} s",
        time, t_cur_));
  }
  u_prev_.swap(u_cur_);
  v_prev_.swap(v_cur_);
  held_geometry_ = false;
  surface_.displacements(u_cur_);
  surface_.velocities(v_cur_);
  if (options_.motion == FaceMotion::Held || options_.motion == FaceMotion::Extrapolated) {
    // The faces jump from where the last DEM step saw them (x_) to the new
    // state under that step's forces: that is the work the DEM sees done on
    // the surface over the jump.
    double work = 0.0;
    for (std::size_t i = 0; i < u_cur_.size(); ++i) {
      work += step_nodal_[i].dot(reference_[i] + u_cur_[i] - x_[i]);
    }
    window_dem_work_ += work;
    total_dem_work_ += work;
  }
  t_prev_ = t_cur_;
  t_cur_ = time;
}

}  // namespace trackbed::coupling
