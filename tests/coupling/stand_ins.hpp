#pragma once
// Minimal stand-ins for the two subdomains, written from the textbook
// formulas, to test the coupling machinery on its own:
//  - HertzSphereDem: one sphere under gravity, Hertz normal contact (eq. 1
//    without damping, or with a linear dashpot), velocity Verlet with the
//    forces evaluated at the end of the step, talking to its boundaries
//    through granular::Boundary exactly as a DEM engine does;
//  - WinklerPlate: the PlateSurface nodes as independent mass-spring
//    oscillators (a bed of springs) integrated with Newmark's average
//    acceleration rule under the coupling forces held over the step.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "plate_surface.hpp"
#include "trackbed/coupling/subcycling.hpp"
#include "trackbed/granular/boundary.hpp"

namespace trackbed::coupling::testing {

class HertzSphereDem final : public TimeSteppingSubdomain {
 public:
  HertzSphereDem(granular::Boundary& boundary, double radius, double mass, double kn,
                 const Eigen::Vector3d& x0, const Eigen::Vector3d& v0, double g = 9.81,
                 double damping = 0.0)
      : boundary_(boundary), r_(radius), m_(mass), kn_(kn), c_(damping), g_(g) {
    x_.push_back(x0);
    v_.push_back(v0);
    rad_.push_back(radius);
    forces();  // a at t0
  }
  [[nodiscard]] std::string name() const override { return "hertz_sphere"; }
  [[nodiscard]] double time() const override { return t_; }
  void advance(double dt) override {
    dt_ = dt;
    v_[0] += 0.5 * dt * a_;
    x_[0] += dt * v_[0];
    t_ += dt;
    forces();
    v_[0] += 0.5 * dt * a_;
  }
  [[nodiscard]] double mechanical_energy() const override {
    return 0.5 * m_ * v_[0].squaredNorm() + m_ * g_ * x_[0].z() + 0.4 * kn_ * std::pow(delta_, 2.5);
  }
  [[nodiscard]] const Eigen::Vector3d& position() const { return x_[0]; }
  [[nodiscard]] const Eigen::Vector3d& velocity() const { return v_[0]; }
  [[nodiscard]] double contact_force() const { return fn_; }
  [[nodiscard]] double overlap() const { return delta_; }

 private:
  void forces() {
    boundary_.begin_step(t_, dt_);
    contacts_.clear();
    boundary_.find_contacts({x_, v_, rad_}, 0.0, contacts_);
    std::vector<Eigen::Vector3d> on_boundary(contacts_.size(), Eigen::Vector3d::Zero());
    Eigen::Vector3d f(0.0, 0.0, -m_ * g_);
    delta_ = 0.0;
    fn_ = 0.0;
    for (std::size_t k = 0; k < contacts_.size(); ++k) {
      const auto& c = contacts_[k];
      if (c.gap >= 0.0) continue;
      const double d = -c.gap;
      const double vn = (v_[0] - c.velocity).dot(c.normal);  // > 0: separating
      const double fn = std::max(0.0, kn_ * std::pow(d, 1.5) - c_ * vn);
      f += fn * c.normal;
      on_boundary[k] = -fn * c.normal;
      delta_ += d;
      fn_ += fn;
    }
    boundary_.apply_contact_forces(contacts_, on_boundary);
    boundary_.end_step(t_, dt_);
    a_ = f / m_;
  }

  granular::Boundary& boundary_;
  double r_, m_, kn_, c_, g_;
  double t_ = 0.0, dt_ = 0.0, delta_ = 0.0, fn_ = 0.0;
  std::vector<Eigen::Vector3d> x_, v_;
  std::vector<double> rad_;
  Eigen::Vector3d a_ = Eigen::Vector3d::Zero();
  std::vector<granular::BoundaryContact> contacts_;
};

class WinklerPlate final : public TimeSteppingSubdomain {
 public:
  /// hold_load: the coupling load is constant over the step (the acceleration
  /// jumps by M^-1 (f_new - f_old) at its start), rather than the trapezoidal
  /// ramp from the previous step's load that plain Newmark implies.
  WinklerPlate(PlateSurface& plate, double node_mass, double node_stiffness, double damping = 0.0,
               bool hold_load = false)
      : plate_(plate), m_(node_mass), k_(node_stiffness), c_(damping), hold_(hold_load) {
    a_.assign(plate.node_count(), Eigen::Vector3d::Zero());
    f_last_.assign(plate.node_count(), Eigen::Vector3d::Zero());
  }
  [[nodiscard]] std::string name() const override { return "winkler_plate"; }
  [[nodiscard]] double time() const override { return t_; }
  void advance(double dt) override {
    // Newmark beta = 1/4, gamma = 1/2 per node: (m + c dt/2 + k dt^2/4) a1 = f - k (u + dt v +
    // dt^2/4 a0) - c (v + dt/2 a0)
    const auto& f = plate_.forces();
    for (std::size_t i = 0; i < a_.size(); ++i) {
      if (hold_) a_[i] += (f[i] - f_last_[i]) / m_;
      f_last_[i] = f[i];
      Eigen::Vector3d& u = plate_.u()[i];
      Eigen::Vector3d& v = plate_.v()[i];
      const Eigen::Vector3d up = u + dt * v + 0.25 * dt * dt * a_[i];
      const Eigen::Vector3d vp = v + 0.5 * dt * a_[i];
      const Eigen::Vector3d a1 =
          (f[i] - k_ * up - c_ * vp) / (m_ + 0.5 * c_ * dt + 0.25 * k_ * dt * dt);
      u = up + 0.25 * dt * dt * a1;
      v = vp + 0.5 * dt * a1;
      a_[i] = a1;
    }
    t_ += dt;
  }
  [[nodiscard]] double mechanical_energy() const override {
    double e = 0.0;
    for (std::size_t i = 0; i < a_.size(); ++i) {
      e += 0.5 * m_ * plate_.v()[i].squaredNorm() + 0.5 * k_ * plate_.u()[i].squaredNorm();
    }
    return e;
  }

 private:
  PlateSurface& plate_;
  double m_, k_, c_;
  bool hold_;
  double t_ = 0.0;
  std::vector<Eigen::Vector3d> a_, f_last_;
};

}  // namespace trackbed::coupling::testing
