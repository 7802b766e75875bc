// One Newton iteration of the closest-point conditions on a curved 8-node face
// (DESIGN.md eqs (19)-(22)), inline: quad8_closest_point iterates it. Private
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

// Component arithmetic of the iteration, written on plain arrays of T (T =
// double): the operations in a fixed order, component by component.
inline double lane_abs(double a) noexcept { return std::abs(a); }
inline double lane_max(double a, double b) noexcept { return std::max(a, b); }
inline double lane_min(double a, double b) noexcept { return std::min(a, b); }

/// The frame at (s, t) and the gradient and Hessian of |x - p|^2 / 2 there.
template <class T>
struct IterationCore {
  T x[3], xs[3], xt[3], xss[3], xst[3], xtt[3], res[3];
  T gs, gt;         // (x - p) . x_s, (x - p) . x_t
  T g11, g12, g22;  // first fundamental form
  T h11, h12, h22;  // full Hessian
};

template <class T>
inline T dot3(const T* a, const T* b) noexcept {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/// `c(k, d)`: component d of monomial coefficient k (component by component).
template <class T, class Coefficient>
inline void iteration_core(const Coefficient& c, T s, T t, const T* p,
                           IterationCore<T>& r) noexcept {
  const T st = s * t, ss = s * s, tt = t * t;
  const T s2 = 2.0 * s, t2 = 2.0 * t, st2 = 2.0 * st, sst = ss * t, stt = s * tt;
  for (int d = 0; d < 3; ++d) {
    r.x[d] = c(0, d) + s * c(1, d) + t * c(2, d) + ss * c(3, d) + st * c(4, d) + tt * c(5, d) +
             sst * c(6, d) + stt * c(7, d);
    r.xs[d] = c(1, d) + s2 * c(3, d) + t * c(4, d) + st2 * c(6, d) + tt * c(7, d);
    r.xt[d] = c(2, d) + s * c(4, d) + t2 * c(5, d) + ss * c(6, d) + st2 * c(7, d);
    r.xss[d] = 2.0 * c(3, d) + t2 * c(6, d);
    r.xst[d] = c(4, d) + s2 * c(6, d) + t2 * c(7, d);
    r.xtt[d] = 2.0 * c(5, d) + s2 * c(7, d);
    r.res[d] = r.x[d] - p[d];
  }
  r.gs = dot3(r.res, r.xs);
  r.gt = dot3(r.res, r.xt);
  r.g11 = dot3(r.xs, r.xs);
  r.g12 = dot3(r.xs, r.xt);
  r.g22 = dot3(r.xt, r.xt);
  r.h11 = r.g11 + dot3(r.res, r.xss);
  r.h12 = r.g12 + dot3(r.res, r.xst);
  r.h22 = r.g22 + dot3(r.res, r.xtt);
}

/// |x(s, t) - p|^2, the backtracking's test (component by component).
template <class T, class Coefficient>
inline T distance2_at(const Coefficient& c, T s, T t, const T* p) noexcept {
  const T st = s * t, ss = s * s, tt = t * t, sst = ss * t, stt = s * tt;
  T r[3];
  for (int d = 0; d < 3; ++d) {
    r[d] = c(0, d) + s * c(1, d) + t * c(2, d) + ss * c(3, d) + st * c(4, d) + tt * c(5, d) +
           sst * c(6, d) + stt * c(7, d) - p[d];
  }
  return dot3(r, r);
}

/// The tangents at (s + ds, t + dt), exact from the frame at (s, t) (x is
/// cubic: x_sst = 2 c6, x_stt = 2 c7).
template <class T, class Coefficient>
inline void tangents_after_step(const Coefficient& c, const IterationCore<T>& f, T ds, T dt, T* xs,
                                T* xt) noexcept {
  const T dsdt2 = 2.0 * ds * dt, dt2 = dt * dt, ds2 = ds * ds;
  for (int d = 0; d < 3; ++d) {
    xs[d] = f.xs[d] + ds * f.xss[d] + dt * f.xst[d] + dsdt2 * c(6, d) + dt2 * c(7, d);
    xt[d] = f.xt[d] + ds * f.xst[d] + dt * f.xtt[d] + ds2 * c(6, d) + dsdt2 * c(7, d);
  }
}

/// 4 next / max_i M_i of Newton's local error estimate (see
/// closest_point_iteration) and the bound of max_i M_i from the face's
/// curvature_bounds kb with the residual terms q6, q7 exact.
template <class T>
inline T estimate_scale(T h11, T h12, T h22, T inv_det, T newton_step) noexcept {
  const T inv_norm =
      lane_max(lane_abs(h22) + lane_abs(h12), lane_abs(h12) + lane_abs(h11)) * inv_det;
  return 2.0 * inv_norm * newton_step * newton_step;
}
template <class T>
inline T bounded_curvature(T kb0, T kb1, T kb2, T kb3, T q6, T q7) noexcept {
  const T f1st = kb1 + lane_abs(q6), f1tt = kb2 + lane_abs(q7);
  return lane_max(kb0 + 2.0 * f1st + f1tt, f1st + 2.0 * f1tt + kb3);
}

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
  const auto c = [&](int k, int d) { return face.c[k][d]; };
  const double pc[3] = {p.x(), p.y(), p.z()};
  IterationCore<double> f;
  iteration_core(c, s, t, pc, f);
  xs_out = Eigen::Vector3d(f.xs[0], f.xs[1], f.xs[2]);
  xt_out = Eigen::Vector3d(f.xt[0], f.xt[1], f.xt[2]);
  const double gs = f.gs, gt = f.gt, g11 = f.g11, g12 = f.g12, g22 = f.g22;
  double h11 = f.h11, h12 = f.h12, h22 = f.h22;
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
  const double newton_step = lane_max(lane_abs(ds), lane_abs(dt));
  double sn = std::clamp(s + ds, -kL, kL), tn = std::clamp(t + dt, -kL, kL);
  if (newton_step > 1e-6) {
    const double phi0 = dot3(f.res, f.res);
    for (int k = 0; k < 40 && distance2_at(c, sn, tn, pc) > phi0; ++k) {
      ds *= 0.5;
      dt *= 0.5;
      sn = std::clamp(s + ds, -kL, kL);
      tn = std::clamp(t + dt, -kL, kL);
    }
  }
  const double step = lane_max(lane_abs(sn - s), lane_abs(tn - t));
  const double g_min = lane_min(g11, g22);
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
    const double scale = estimate_scale(h11, h12, h22, inv_det, newton_step);
    double c6[3] = {face.c[6].x(), face.c[6].y(), face.c[6].z()};
    double c7[3] = {face.c[7].x(), face.c[7].y(), face.c[7].z()};
    const double q6 = 2.0 * dot3(f.res, c6), q7 = 2.0 * dot3(f.res, c7);
    const auto& kb = face.curvature_bounds;
    bool settled =
        converged_step(scale * bounded_curvature(kb[0], kb[1], kb[2], kb[3], q6, q7), g_min);
    if (!settled) {
      const double a = dot3(f.xs, f.xss), b = dot3(f.xs, f.xst), cc = dot3(f.xs, f.xtt);
      const double d = dot3(f.xt, f.xss), e = dot3(f.xt, f.xst), g = dot3(f.xt, f.xtt);
      const double f1st = std::abs(2.0 * b + d + q6), f1tt = std::abs(2.0 * e + cc + q7);
      settled = converged_step(scale * std::max(3.0 * std::abs(a) + 2.0 * f1st + f1tt,
                                                f1st + 2.0 * f1tt + 3.0 * std::abs(g)),
                               g_min);
    }
    if (settled) {
      // Exact tangents at the new iterate from this frame: the normal is then
      // that of the accepted point.
      double xs[3], xt[3];
      tangents_after_step(c, f, ds, dt, xs, xt);
      xs_out = Eigen::Vector3d(xs[0], xs[1], xs[2]);
      xt_out = Eigen::Vector3d(xt[0], xt[1], xt[2]);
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
