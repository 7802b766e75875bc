#include "trackbed/coupling/quad8_face.hpp"

#include <fmt/format.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "trackbed/continuum/quad8.hpp"

namespace trackbed::coupling {
namespace {

namespace q8 = trackbed::continuum::quad8;

/// Second derivatives of the quad8 shape functions: d2N/ds2, d2N/dsdt, d2N/dt2.
/// Corners: N = (1/4)(1+si s)(1+ti t)(si s+ti t-1) gives Nss = (1+ti t)/2,
/// Ntt = (1+si s)/2, Nst = si ti (2 si s + 2 ti t + 1)/4 (si^2 = ti^2 = 1).
/// Mid-sides (si = 0): Nss = -(1+ti t), Nst = -ti s, Ntt = 0; (ti = 0): the mirror.
struct SecondDerivatives {
  std::array<double, 8> ss{}, st{}, tt{};
};

SecondDerivatives shape_second_derivatives(double s, double t) noexcept {
  SecondDerivatives d;
  for (int i = 0; i < 4; ++i) {
    const double si = q8::kNodeCoords[i][0], ti = q8::kNodeCoords[i][1];
    d.ss[i] = 0.5 * (1.0 + ti * t);
    d.tt[i] = 0.5 * (1.0 + si * s);
    d.st[i] = 0.25 * si * ti * (2.0 * si * s + 2.0 * ti * t + 1.0);
  }
  for (int i = 4; i < 8; ++i) {
    const double si = q8::kNodeCoords[i][0], ti = q8::kNodeCoords[i][1];
    if (si == 0.0) {
      d.ss[i] = -(1.0 + ti * t);
      d.st[i] = -ti * s;
      d.tt[i] = 0.0;
    } else {
      d.ss[i] = 0.0;
      d.st[i] = -si * t;
      d.tt[i] = -(1.0 + si * s);
    }
  }
  return d;
}

/// x, dx/ds, dx/dt at (s, t).
struct Frame {
  Eigen::Vector3d x, xs, xt;
};

Frame frame(const Quad8Nodes& x, double s, double t) noexcept {
  const auto n = q8::shape(s, t);
  const auto d = q8::shape_derivatives(s, t);
  Frame f{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  for (int i = 0; i < 8; ++i) {
    f.x += n[i] * x[i];
    f.xs += d[0][i] * x[i];
    f.xt += d[1][i] * x[i];
  }
  return f;
}

/// Characteristic size of the face (largest corner-to-corner diagonal) [m],
/// the length scale of the degeneracy tests.
double face_size(const Quad8Nodes& x) noexcept {
  return std::max((x[2] - x[0]).norm(), (x[3] - x[1]).norm());
}

double squared_distance(const Quad8Nodes& x, const Eigen::Vector3d& p, double s,
                        double t) noexcept {
  return (quad8_point(x, s, t) - p).squaredNorm();
}

}  // namespace

Eigen::Vector3d quad8_point(const Quad8Nodes& x, double s, double t) noexcept {
  const auto n = q8::shape(s, t);
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (int i = 0; i < 8; ++i) p += n[i] * x[i];
  return p;
}

Eigen::Vector3d quad8_normal(const Quad8Nodes& x, double s, double t) noexcept {
  const Frame f = frame(x, s, t);
  const Eigen::Vector3d n = f.xs.cross(f.xt);
  const double len = n.norm();
  const double h = face_size(x);
  if (!(len > 1e-14 * h * h)) return Eigen::Vector3d::Zero();
  return n / len;
}

Quad8InverseXY quad8_inverse_xy(const Quad8Nodes& x, double px, double py,
                                const Quad8NewtonOptions& options) {
  const double h = face_size(x);
  Quad8InverseXY r;
  // Newton on eqs (19)-(22): J = [dx/ds dx/dt; dy/ds dy/dt], delta = J^-1 (p - x(s,t)).
  // From (s, t) = (0, 0) the first step is the inverse of the affine map at the centre.
  for (int it = 0; it < options.max_iterations; ++it) {
    const Frame f = frame(x, r.s, r.t);
    const double fx = px - f.x.x(), fy = py - f.x.y();
    const double det = f.xs.x() * f.xt.y() - f.xt.x() * f.xs.y();
    if (!(std::abs(det) > 1e-12 * h * h)) {
      throw std::runtime_error(fmt::format(
          "quad8_inverse_xy: the face's plan-view Jacobian is singular at (s, t) = ({}, {}) "
          "(det = {:.3e} m^2 for a face of size {:.3e} m): the face is vertical or degenerate "
          "in x-y; use quad8_closest_point for faces that are not horizontal-ish",
          r.s, r.t, det, h));
    }
    const double ds = (f.xt.y() * fx - f.xt.x() * fy) / det;
    const double dt = (-f.xs.y() * fx + f.xs.x() * fy) / det;
    r.s += ds;
    r.t += dt;
    r.iterations = it + 1;
    if (std::max(std::abs(ds), std::abs(dt)) <= options.step_tolerance) {
      r.inside = std::abs(r.s) <= 1.0 + options.inside_tolerance &&
                 std::abs(r.t) <= 1.0 + options.inside_tolerance;
      return r;
    }
  }
  throw std::runtime_error(fmt::format(
      "quad8_inverse_xy: Newton did not converge in {} iterations for the point ({}, {}) "
      "(last iterate s = {}, t = {}): the point is far outside the face or the face is folded; "
      "check the face's node order and the point",
      options.max_iterations, px, py, r.s, r.t));
}

Quad8ClosestPoint quad8_closest_point(const Quad8Nodes& x, const Eigen::Vector3d& p,
                                      const Quad8NewtonOptions& options) {
  const double h = face_size(x);
  if (!(h > 0.0) || !std::isfinite(h)) {
    throw std::runtime_error(
        "quad8_closest_point: degenerate face (coincident or non-finite corner nodes); "
        "check the surface's node coordinates");
  }
  const double h2 = h * h;

  // Start: affine map at the centre, x ~ x0 + xs s + xt t, least squares for (s, t).
  double s = 0.0, t = 0.0;
  {
    const Frame f = frame(x, 0.0, 0.0);
    const Eigen::Vector3d d = p - f.x;
    const double a = f.xs.squaredNorm(), b = f.xs.dot(f.xt), c = f.xt.squaredNorm();
    const double det = a * c - b * b;
    if (!(det > 1e-20 * h2 * h2)) {
      throw std::runtime_error(fmt::format(
          "quad8_closest_point: degenerate face (tangents at the centre are parallel, "
          "|xs x xt|^2 = {:.3e} m^4 for a face of size {:.3e} m); check the face's node order",
          det, h));
    }
    const double gs = f.xs.dot(d), gt = f.xt.dot(d);
    s = std::clamp((c * gs - b * gt) / det, -1.0, 1.0);
    t = std::clamp((a * gt - b * gs) / det, -1.0, 1.0);
  }

  Quad8ClosestPoint r;
  for (int it = 0; it < options.max_iterations; ++it) {
    const Frame f = frame(x, s, t);
    const SecondDerivatives dd = shape_second_derivatives(s, t);
    Eigen::Vector3d xss = Eigen::Vector3d::Zero(), xst = Eigen::Vector3d::Zero(),
                    xtt = Eigen::Vector3d::Zero();
    for (int i = 0; i < 8; ++i) {
      xss += dd.ss[i] * x[i];
      xst += dd.st[i] * x[i];
      xtt += dd.tt[i] * x[i];
    }
    const Eigen::Vector3d res = f.x - p;
    const double gs = res.dot(f.xs), gt = res.dot(f.xt);
    // First fundamental form (Gauss-Newton part) and full Hessian of |x - p|^2 / 2.
    const double g11 = f.xs.squaredNorm(), g12 = f.xs.dot(f.xt), g22 = f.xt.squaredNorm();
    double h11 = g11 + res.dot(xss), h12 = g12 + res.dot(xst), h22 = g22 + res.dot(xtt);
    if (!(h11 > 0.0 && h22 > 0.0 && h11 * h22 - h12 * h12 > 1e-12 * g11 * g22)) {
      h11 = g11;  // curvature terms make it indefinite: fall back to Gauss-Newton
      h12 = g12;
      h22 = g22;
    }
    // Active set of the box [-1, 1]^2: a bound is active when the descent
    // direction -g points out of the face there.
    const bool s_active = (s >= 1.0 && gs < 0.0) || (s <= -1.0 && gs > 0.0);
    const bool t_active = (t >= 1.0 && gt < 0.0) || (t <= -1.0 && gt > 0.0);
    double ds = 0.0, dt = 0.0;
    if (!s_active && !t_active) {
      const double det = h11 * h22 - h12 * h12;
      if (!(det > 0.0)) {
        throw std::runtime_error(fmt::format(
            "quad8_closest_point: singular metric at (s, t) = ({}, {}); the face is folded "
            "or degenerate",
            s, t));
      }
      ds = -(h22 * gs - h12 * gt) / det;
      dt = -(h11 * gt - h12 * gs) / det;
    } else if (!s_active) {
      ds = -gs / h11;
    } else if (!t_active) {
      dt = -gt / h22;
    }
    // Projected step. Backtracking on the squared distance guards the far
    // field only: below 1e-6 in (s, t) the Newton step is trusted, since the
    // change of |x - p|^2 is then of the order of its rounding error.
    const double newton_step = std::max(std::abs(ds), std::abs(dt));
    double sn = std::clamp(s + ds, -1.0, 1.0), tn = std::clamp(t + dt, -1.0, 1.0);
    if (newton_step > 1e-6) {
      const double phi0 = res.squaredNorm();
      for (int k = 0; k < 40 && squared_distance(x, p, sn, tn) > phi0; ++k) {
        ds *= 0.5;
        dt *= 0.5;
        sn = std::clamp(s + ds, -1.0, 1.0);
        tn = std::clamp(t + dt, -1.0, 1.0);
      }
    }
    const double step = std::max(std::abs(sn - s), std::abs(tn - t));
    s = sn;
    t = tn;
    r.iterations = it + 1;
    // Rounding floor of the step: the residual x - p carries an error of a
    // few ulps of the coordinates, i.e. |p| eps / |dx/ds| in (s, t).
    const double floor = 32.0 * std::numeric_limits<double>::epsilon() *
                         (p.lpNorm<Eigen::Infinity>() + h) / std::sqrt(std::min(g11, g22));
    const double tol = std::max(options.step_tolerance, floor);
    if (step <= tol || newton_step <= tol) {
      r.s = s;
      r.t = t;
      r.point = quad8_point(x, s, t);
      r.normal = quad8_normal(x, s, t);
      // Inside when no bound is active at the solution: the unconstrained
      // (Gauss-Newton) step along a clamped coordinate would leave the face by
      // more than options.inside_tolerance.
      const Frame fe = frame(x, s, t);
      const Eigen::Vector3d re = fe.x - p;
      const double ds_free = -re.dot(fe.xs) / fe.xs.squaredNorm();
      const double dt_free = -re.dot(fe.xt) / fe.xt.squaredNorm();
      const double itol = options.inside_tolerance;
      const bool s_out = (s >= 1.0 && ds_free > itol) || (s <= -1.0 && ds_free < -itol);
      const bool t_out = (t >= 1.0 && dt_free > itol) || (t <= -1.0 && dt_free < -itol);
      r.inside = !s_out && !t_out;
      return r;
    }
  }
  throw std::runtime_error(fmt::format(
      "quad8_closest_point: Newton did not converge in {} iterations for the point "
      "({}, {}, {}) (last iterate s = {}, t = {}); the face is strongly distorted or folded",
      options.max_iterations, p.x(), p.y(), p.z(), s, t));
}

std::array<Eigen::Vector3d, 8> equivalent_nodal_forces(double s, double t,
                                                       const Eigen::Vector3d& force) noexcept {
  const auto n = q8::shape(s, t);
  std::array<Eigen::Vector3d, 8> f;
  for (int i = 0; i < 8; ++i) f[i] = n[i] * force;
  return f;
}

}  // namespace trackbed::coupling
