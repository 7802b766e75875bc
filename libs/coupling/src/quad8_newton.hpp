// One Newton iteration of the closest-point conditions on a curved 8-node face
// (DESIGN.md eqs (19)-(22)), inline: quad8_closest_point iterates it, and the FE
// face set's narrow phase runs the first iteration of its warm-started solves
// in a batch over many spheres (the same arithmetic, so the same bits). Private
// to the library.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>

#include "trackbed/coupling/quad8_face.hpp"

namespace trackbed::coupling::detail {

/// x and its first and second derivatives at (s, t) from the monomial form [m].
struct PolyFrame {
  Eigen::Vector3d x, xs, xt, xss, xst, xtt;
};

inline PolyFrame poly_frame(const Quad8Polynomial& f, double s, double t) noexcept {
  const auto& c = f.c;
  const double st = s * t, ss = s * s, tt = t * t;
  PolyFrame r;
  r.x = c[0] + s * c[1] + t * c[2] + ss * c[3] + st * c[4] + tt * c[5] + (ss * t) * c[6] +
        (s * tt) * c[7];
  r.xs = c[1] + (2.0 * s) * c[3] + t * c[4] + (2.0 * st) * c[6] + tt * c[7];
  r.xt = c[2] + s * c[4] + (2.0 * t) * c[5] + ss * c[6] + (2.0 * st) * c[7];
  r.xss = 2.0 * c[3] + (2.0 * t) * c[6];
  r.xst = c[4] + (2.0 * s) * c[6] + (2.0 * t) * c[7];
  r.xtt = 2.0 * c[5] + (2.0 * s) * c[7];
  return r;
}

inline Eigen::Vector3d poly_point(const Quad8Polynomial& f, double s, double t) noexcept {
  const auto& c = f.c;
  return c[0] + s * c[1] + t * c[2] + (s * s) * c[3] + (s * t) * c[4] + (t * t) * c[5] +
         (s * s * t) * c[6] + (s * t * t) * c[7];
}

/// Iterates are kept in the enlarged box [-kEnlarged, kEnlarged]^2 (the quad8
/// map extrapolated), so that a point just outside the face converges to its
/// stationary point there and is recognised as outside.
inline constexpr double kEnlarged = 1.5;

/// Square of the rounding floor's length scale for point p [m^2]: the residual
/// x - p carries an error of a few ulps of the coordinates, so a step in (s, t)
/// below 32 eps (|p| + h) / |dx/ds| is noise. A step d is converged when
/// d <= max(step_tolerance, floor), tested as d^2 g <= floor_length^2 with
/// g = min(|x_s|^2, |x_t|^2): no square root or division per iteration.
inline double rounding_floor_length2(const Quad8Polynomial& face, const Eigen::Vector3d& p) {
  const double l =
      32.0 * std::numeric_limits<double>::epsilon() * (p.lpNorm<Eigen::Infinity>() + face.size);
  return l * l;
}

enum class NewtonStep {
  Converged,  ///< (s, t) is accepted; xs, xt are the tangents there
  Continue,   ///< (s, t) moved; iterate again
  Singular,   ///< the metric is singular at (s, t) (folded extrapolation): stop
};

/// One iteration from (s, t), updated in place; xs, xt receive the tangents of
/// the frame it evaluated (on Converged through the quadratic estimate: the
/// exact tangents at the new iterate). `floor_length2` from
/// rounding_floor_length2(face, p).
inline NewtonStep closest_point_iteration(const Quad8Polynomial& face, const Eigen::Vector3d& p,
                                          const Quad8NewtonOptions& options, double floor_length2,
                                          double& s, double& t, Eigen::Vector3d& xs_out,
                                          Eigen::Vector3d& xt_out) noexcept {
  constexpr double kL = kEnlarged;
  auto converged_step = [&](double d, double g_min) {
    return d <= options.step_tolerance || d * d * g_min <= floor_length2;
  };
  const PolyFrame f = poly_frame(face, s, t);
  xs_out = f.xs;
  xt_out = f.xt;
  const Eigen::Vector3d &xss = f.xss, &xst = f.xst, &xtt = f.xtt;
  const Eigen::Vector3d res = f.x - p;
  const double gs = res.dot(f.xs), gt = res.dot(f.xt);
  // First fundamental form (Gauss-Newton part) and full Hessian of |x - p|^2 / 2.
  const double g11 = f.xs.squaredNorm(), g12 = f.xs.dot(f.xt), g22 = f.xt.squaredNorm();

  double h11 = g11 + res.dot(xss), h12 = g12 + res.dot(xst), h22 = g22 + res.dot(xtt);
  bool full_hessian = true;
  if (!(h11 > 0.0 && h22 > 0.0 && h11 * h22 - h12 * h12 > 1e-12 * g11 * g22)) {
    h11 = g11;  // curvature terms make it indefinite: fall back to Gauss-Newton
    h12 = g12;
    h22 = g22;
    full_hessian = false;
  }
  const double det = h11 * h22 - h12 * h12;
  if (!(det > 0.0)) return NewtonStep::Singular;
  const double inv_det = 1.0 / det;  // one division per iteration: it dominates the latency
  double ds = -(h22 * gs - h12 * gt) * inv_det;
  double dt = -(h11 * gt - h12 * gs) * inv_det;
  // Backtracking on the squared distance guards the far field only: below
  // 1e-6 in (s, t) the Newton step is trusted, since the change of |x - p|^2
  // is then of the order of its rounding error.
  const double newton_step = std::max(std::abs(ds), std::abs(dt));
  double sn = std::clamp(s + ds, -kL, kL), tn = std::clamp(t + dt, -kL, kL);
  if (newton_step > 1e-6) {
    const double phi0 = res.squaredNorm();
    for (int k = 0; k < 40 && (poly_point(face, sn, tn) - p).squaredNorm() > phi0; ++k) {
      ds *= 0.5;
      dt *= 0.5;
      sn = std::clamp(s + ds, -kL, kL);
      tn = std::clamp(t + dt, -kL, kL);
    }
  }
  const double step = std::max(std::abs(sn - s), std::abs(tn - t));
  const double g_min = std::min(g11, g22);
  if (options.quadratic_estimate && full_hessian && newton_step <= 1e-4 && sn == s + ds &&
      tn == t + dt) {
    // Newton's local error estimate: after the full step d = (ds, dt) the
    // residual of the conditions F = ((x - p).xs, (x - p).xt) is
    // F''(d, d) / 2 to third order, so the next step would be
    // |H^-1 F''(d, d)| / 2 <= |H^-1|_inf max_i M_i |d|_inf^2 / 2, with M_i
    // the sums of |d2 F_i / du_j du_k| (x_sss = x_ttt = 0, x_sst = 2 c6,
    // x_stt = 2 c7). When four times that is below the tolerance, the iterate
    // after this step is what the plain test would accept one frame later (the
    // warm-started solve of a sphere that moved a little: one frame instead of
    // two). M_i first from the face's curvature_bounds (the residual terms
    // exact): enough for a sphere at rest; else from the derivatives at the
    // iterate (six more products).
    const double inv_norm =
        std::max(std::abs(h22) + std::abs(h12), std::abs(h12) + std::abs(h11)) * inv_det;
    const double scale = 2.0 * inv_norm * newton_step * newton_step;  // 4 next / max M_i
    const double q6 = 2.0 * res.dot(face.c[6]), q7 = 2.0 * res.dot(face.c[7]);
    const auto& kb = face.curvature_bounds;
    double f1st = kb[1] + std::abs(q6), f1tt = kb[2] + std::abs(q7);
    bool settled = converged_step(
        scale * std::max(kb[0] + 2.0 * f1st + f1tt, f1st + 2.0 * f1tt + kb[3]), g_min);
    if (!settled) {
      const double a = f.xs.dot(xss), b = f.xs.dot(xst), c = f.xs.dot(xtt);
      const double d = f.xt.dot(xss), e = f.xt.dot(xst), g = f.xt.dot(xtt);
      f1st = std::abs(2.0 * b + d + q6);
      f1tt = std::abs(2.0 * e + c + q7);
      settled = converged_step(scale * std::max(3.0 * std::abs(a) + 2.0 * f1st + f1tt,
                                                f1st + 2.0 * f1tt + 3.0 * std::abs(g)),
                               g_min);
    }
    if (settled) {
      // Exact tangents at the new iterate from this frame (x is cubic): the
      // normal is then that of the accepted point.
      xs_out = f.xs + ds * xss + dt * xst + (2.0 * ds * dt) * face.c[6] + (dt * dt) * face.c[7];
      xt_out = f.xt + ds * xst + dt * xtt + (ds * ds) * face.c[6] + (2.0 * ds * dt) * face.c[7];
      s = sn;
      t = tn;
      return NewtonStep::Converged;
    }
  }
  s = sn;
  t = tn;
  if (converged_step(step, g_min) || converged_step(newton_step, g_min))
    return NewtonStep::Converged;
  return NewtonStep::Continue;
}

/// The first iteration of a warm-started solve, run ahead (the FE face set's
/// batches): (s, t) from the clamped start through that iteration, the step's
/// outcome and the tangents it left.
struct FirstIteration {
  NewtonStep step = NewtonStep::Continue;
  double s = 0.0, t = 0.0;
  Eigen::Vector3d xs = Eigen::Vector3d::Zero(), xt = Eigen::Vector3d::Zero();
};

/// quad8_closest_point(face, p, options, start) whose first iteration is
/// `first` (computed from that start with closest_point_iteration): the same
/// result, bit for bit, without repeating the iteration.
[[nodiscard]] Quad8ClosestPoint closest_point_after(const Quad8Polynomial& face,
                                                    const Eigen::Vector3d& p,
                                                    const Quad8NewtonOptions& options,
                                                    const Eigen::Vector2d& start,
                                                    const FirstIteration& first);

/// The unit normal x_s x x_t / |x_s x x_t| from converged tangents, or false
/// when they are degenerate (|x_s x x_t| <= 1e-14 h^2).
inline bool unit_normal(const Quad8Polynomial& face, const Eigen::Vector3d& xs,
                        const Eigen::Vector3d& xt, Eigen::Vector3d& normal) noexcept {
  const Eigen::Vector3d n = xs.cross(xt);
  const double len = n.norm();
  if (!(len > 1e-14 * face.size * face.size)) return false;
  normal = n / len;
  return true;
}

}  // namespace trackbed::coupling::detail
