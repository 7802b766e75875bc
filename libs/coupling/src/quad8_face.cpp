#include "trackbed/coupling/quad8_face.hpp"

#include <fmt/format.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include "trackbed/continuum/quad8.hpp"

namespace trackbed::coupling {
namespace {

namespace q8 = trackbed::continuum::quad8;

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

/// x and its first and second derivatives at (s, t) from the monomial form.
struct PolyFrame {
  Eigen::Vector3d x, xs, xt, xss, xst, xtt;
};

PolyFrame poly_frame(const Quad8Polynomial& f, double s, double t) noexcept {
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

Eigen::Vector3d poly_point(const Quad8Polynomial& f, double s, double t) noexcept {
  const auto& c = f.c;
  return c[0] + s * c[1] + t * c[2] + (s * s) * c[3] + (s * t) * c[4] + (t * t) * c[5] +
         (s * s * t) * c[6] + (s * t * t) * c[7];
}

Eigen::Vector3d poly_normal(const Quad8Polynomial& f, double s, double t) noexcept {
  const PolyFrame fr = poly_frame(f, s, t);
  const Eigen::Vector3d n = fr.xs.cross(fr.xt);
  const double len = n.norm();
  if (!(len > 1e-14 * f.size * f.size)) return Eigen::Vector3d::Zero();
  return n / len;
}

}  // namespace

Quad8Polynomial quad8_polynomial(const Quad8Nodes& x) noexcept {
  // Expanded quad8 functions: corner (si, ti): (-1 + s^2 + t^2 + si ti s t +
  // ti s^2 t + si s t^2) / 4; mid-side (0, ti): (1 + ti t - s^2 - ti s^2 t) / 2;
  // mid-side (si, 0): (1 + si s - t^2 - si s t^2) / 2.
  Quad8Polynomial f;
  for (auto& c : f.c) c.setZero();
  for (int i = 0; i < 4; ++i) {
    const double si = q8::kNodeCoords[i][0], ti = q8::kNodeCoords[i][1];
    const Eigen::Vector3d q = 0.25 * x[i];
    f.c[0] -= q;
    f.c[3] += q;
    f.c[5] += q;
    f.c[4] += (si * ti) * q;
    f.c[6] += ti * q;
    f.c[7] += si * q;
  }
  for (int i = 4; i < 8; ++i) {
    const double si = q8::kNodeCoords[i][0], ti = q8::kNodeCoords[i][1];
    const Eigen::Vector3d h = 0.5 * x[i];
    f.c[0] += h;
    if (si == 0.0) {
      f.c[2] += ti * h;
      f.c[3] -= h;
      f.c[6] -= ti * h;
    } else {
      f.c[1] += si * h;
      f.c[5] -= h;
      f.c[7] -= si * h;
    }
  }
  f.nodes = x;
  f.size = face_size(x);
  return f;
}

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
  return quad8_closest_point(x, p, options, std::nullopt);
}

Quad8ClosestPoint quad8_closest_point(const Quad8Nodes& x, const Eigen::Vector3d& p,
                                      const Quad8NewtonOptions& options,
                                      std::optional<Eigen::Vector2d> start) {
  return quad8_closest_point(quad8_polynomial(x), p, options, start);
}

Quad8ClosestPoint quad8_closest_point(const Quad8Polynomial& face, const Eigen::Vector3d& p,
                                      const Quad8NewtonOptions& options,
                                      std::optional<Eigen::Vector2d> start) {
  const Quad8Nodes& x = face.nodes;
  const double h = face.size;
  if (!(h > 0.0) || !std::isfinite(h)) {
    throw std::runtime_error(
        "quad8_closest_point: degenerate face (coincident or non-finite corner nodes); "
        "check the surface's node coordinates");
  }
  const double h2 = h * h;

  // Phase 1: unconstrained Newton on the closest-point conditions. Iterates are
  // kept in the enlarged box [-L, L]^2 (the quad8 map extrapolated), so that a
  // point just outside the face converges to its stationary point there and is
  // recognised as outside; far outside, the iterate sticks to the enlarged box.
  constexpr double kL = 1.5;
  double s = 0.0, t = 0.0;
  if (start) {
    // Warm start (e.g. the last step's solution for the same sphere and face).
    s = std::clamp(start->x(), -kL, kL);
    t = std::clamp(start->y(), -kL, kL);
  } else {
    // Affine map at the centre, x ~ x0 + xs s + xt t, least squares for (s, t).
    const Eigen::Vector3d& fxs = face.c[1];
    const Eigen::Vector3d& fxt = face.c[2];
    const Eigen::Vector3d d = p - face.c[0];
    const double a = fxs.squaredNorm(), b = fxs.dot(fxt), c = fxt.squaredNorm();
    const double det = a * c - b * b;
    if (!(det > 1e-20 * h2 * h2)) {
      throw std::runtime_error(fmt::format(
          "quad8_closest_point: degenerate face (tangents at the centre are parallel, "
          "|xs x xt|^2 = {:.3e} m^4 for a face of size {:.3e} m); check the face's node order",
          det, h));
    }
    const double gs = fxs.dot(d), gt = fxt.dot(d);
    s = std::clamp((c * gs - b * gt) / det, -kL, kL);
    t = std::clamp((a * gt - b * gs) / det, -kL, kL);
  }

  Quad8ClosestPoint r;
  // Newton from (s, t) with at most `iterations` steps; true when converged.
  // Tangents of the last frame Newton evaluated: at convergence they are those
  // at the solution to within the last step (<= the tolerance in (s, t)), so the
  // normal needs no further evaluation.
  Eigen::Vector3d last_xs = Eigen::Vector3d::Zero(), last_xt = Eigen::Vector3d::Zero();
  bool have_last = false;
  auto newton = [&](int iterations) {
    int at_enlarged_bound = 0;
    for (int it = 0; it < iterations; ++it) {
      const PolyFrame f = poly_frame(face, s, t);
      last_xs = f.xs;
      last_xt = f.xt;
      have_last = true;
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
      if (!(det > 0.0)) return false;  // singular metric (folded extrapolation)
      double ds = -(h22 * gs - h12 * gt) / det;
      double dt = -(h11 * gt - h12 * gs) / det;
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
      // Rounding floor of the step: the residual x - p carries an error of a
      // few ulps of the coordinates, i.e. |p| eps / |dx/ds| in (s, t).
      const double floor = 32.0 * std::numeric_limits<double>::epsilon() *
                           (p.lpNorm<Eigen::Infinity>() + h) / std::sqrt(std::min(g11, g22));
      const double tol = std::max(options.step_tolerance, floor);
      if (options.quadratic_estimate && full_hessian && newton_step <= 1e-4 && sn == s + ds &&
          tn == t + dt) {
        // Newton's local error estimate: after the full step d = (ds, dt) the
        // residual of the conditions F = ((x - p).xs, (x - p).xt) is
        // F''(d, d) / 2 to third order, so the next step would be
        // |H^-1 F''(d, d)| / 2 <= |H^-1|_inf max_i M_i |d|_inf^2 / 2, with M_i
        // the sums of |d2 F_i / du_j du_k| from the exact second derivatives of
        // the quad8 polynomial at the iterate (x_sss = x_ttt = 0,
        // x_sst = 2 c6, x_stt = 2 c7). When four times that is below the
        // tolerance, the iterate after this step is what the plain test would
        // accept one frame later (the warm-started solve of a sphere that
        // moved a little: one frame instead of two).
        const double a = f.xs.dot(xss), b = f.xs.dot(xst), c = f.xs.dot(xtt);
        const double d = f.xt.dot(xss), e = f.xt.dot(xst), g = f.xt.dot(xtt);
        const double q6 = 2.0 * res.dot(face.c[6]), q7 = 2.0 * res.dot(face.c[7]);
        const double f1st = std::abs(2.0 * b + d + q6), f1tt = std::abs(2.0 * e + c + q7);
        const double m1 = 3.0 * std::abs(a) + 2.0 * f1st + f1tt;
        const double m2 = f1st + 2.0 * f1tt + 3.0 * std::abs(g);
        const double det_h = h11 * h22 - h12 * h12;
        const double inv_norm =
            std::max(std::abs(h22) + std::abs(h12), std::abs(h12) + std::abs(h11)) / det_h;
        const double next = 0.5 * inv_norm * std::max(m1, m2) * newton_step * newton_step;
        if (4.0 * next <= tol) {
          // Exact tangents at the new iterate from this frame (x is cubic):
          // the normal is then that of the accepted point.
          last_xs =
              f.xs + ds * xss + dt * xst + (2.0 * ds * dt) * face.c[6] + (dt * dt) * face.c[7];
          last_xt =
              f.xt + ds * xst + dt * xtt + (ds * ds) * face.c[6] + (2.0 * ds * dt) * face.c[7];
          s = sn;
          t = tn;
          ++r.iterations;
          return true;
        }
      }
      s = sn;
      t = tn;
      ++r.iterations;
      if (step <= tol || newton_step <= tol) return true;
      at_enlarged_bound = (std::abs(s) >= kL || std::abs(t) >= kL) ? at_enlarged_bound + 1 : 0;
      if (at_enlarged_bound >= 3) return false;  // far outside: the edges decide
    }
    return false;
  };
  bool converged = newton(options.max_iterations);
  if (!converged && std::abs(s) < 1.0 && std::abs(t) < 1.0) {
    // A slow or cycling Newton (a strongly curved or dimpled face, a point far
    // from it against its curvature radius): restart from the nearest of a
    // 9 x 9 sample of the face, where the distance function is convex near its
    // minimum, with twice the iterations.
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 9; ++i) {
      for (int j = 0; j < 9; ++j) {
        const double si = -1.0 + 0.25 * i, tj = -1.0 + 0.25 * j;
        const double d2 = (poly_point(face, si, tj) - p).squaredNorm();
        if (d2 < best) {
          best = d2;
          s = si;
          t = tj;
        }
      }
    }
    converged = newton(2 * options.max_iterations);
    if (!converged && std::abs(s) < 1.0 && std::abs(t) < 1.0) {
      // Far from a curved face Newton's tail can be linear and slow: accept a
      // stationary point where x - p is normal to the surface within 1e-9 rad
      // (the closest point is then fixed to ~1e-9 of the distance).
      const PolyFrame f = poly_frame(face, s, t);
      last_xs = f.xs;
      last_xt = f.xt;
      const Eigen::Vector3d res = f.x - p;
      converged = std::max(std::abs(res.dot(f.xs)) / f.xs.norm(),
                           std::abs(res.dot(f.xt)) / f.xt.norm()) <= 1e-9 * res.norm();
    }
  }
  const double itol = options.inside_tolerance;
  if (converged && std::abs(s) <= 1.0 + itol && std::abs(t) <= 1.0 + itol) {
    r.s = std::clamp(s, -1.0, 1.0);
    r.t = std::clamp(t, -1.0, 1.0);
    r.point = poly_point(face, r.s, r.t);
    const Eigen::Vector3d n = last_xs.cross(last_xt);
    const double len = n.norm();
    if (have_last && r.s == s && r.t == t && len > 1e-14 * h2) {
      r.normal = n / len;
    } else {
      r.normal = poly_normal(face, r.s, r.t);
    }
    r.inside = true;
    return r;
  }
  if (!converged && std::abs(s) < 1.0 && std::abs(t) < 1.0 && !options.throw_on_failure) {
    r.s = s;
    r.t = t;
    r.point = poly_point(face, s, t);
    r.normal = poly_normal(face, s, t);
    r.inside = true;
    r.converged = false;
    return r;
  }
  if (!converged && std::abs(s) < 1.0 && std::abs(t) < 1.0) {
    throw std::runtime_error(fmt::format(
        "quad8_closest_point: Newton did not converge in {} iterations (and {} more from the "
        "nearest of 81 face samples) for the point ({}, {}, {}) (last iterate s = {}, t = {}, "
        "inside the face); the face is strongly distorted or folded: refine the FE mesh at "
        "the coupled surface",
        options.max_iterations, 2 * options.max_iterations, p.x(), p.y(), p.z(), s, t));
  }
  if (options.interior_only) {
    r.s = s;
    r.t = t;
    r.inside = false;
    return r;
  }

  // Phase 2: the point projects outside the face: the closest point lies on
  // an edge. Each edge is the quadratic x(u) = xm + u (xb - xa)/2 + u^2
  // ((xa + xb)/2 - xm) through its corners a (u = -1), b (u = +1) and mid-side
  // m, so the stationarity condition (x(u) - p) . x'(u) = 0 is a cubic in u,
  // solved exactly on [-1, 1] (end points included).
  struct Edge {
    int a, b, m;
    bool along_s;
    double fixed;
  };
  static constexpr Edge kEdges[4] = {
      {0, 1, 4, true, -1.0}, {1, 2, 5, false, 1.0}, {3, 2, 6, true, 1.0}, {0, 3, 7, false, -1.0}};
  double best = std::numeric_limits<double>::infinity();
  // The corners first: their distance bounds the answer, and an edge whose
  // bounding box lies farther cannot hold a nearer point, so its cubic is not
  // solved (exact pruning: x(u) = chord(u) - (1 - u^2) C lies in the box of
  // its corners extended by -C).
  for (int k = 0; k < 4; ++k) {
    const double d2 = (x[k] - p).squaredNorm();
    if (d2 < best) {
      best = d2;
      r.s = q8::kNodeCoords[k][0];
      r.t = q8::kNodeCoords[k][1];
    }
  }
  for (const Edge& e : kEdges) {
    {
      const Eigen::Vector3d off = x[e.m] - 0.5 * (x[e.a] + x[e.b]);  // = -C
      const Eigen::Vector3d lo = x[e.a].cwiseMin(x[e.b]) + off.cwiseMin(0.0);
      const Eigen::Vector3d hi = x[e.a].cwiseMax(x[e.b]) + off.cwiseMax(0.0);
      const Eigen::Vector3d d = (lo - p).cwiseMax(p - hi).cwiseMax(0.0);
      if (d.squaredNorm() >= best) continue;
    }
    const Eigen::Vector3d A = x[e.m] - p;
    const Eigen::Vector3d B = 0.5 * (x[e.b] - x[e.a]);
    const Eigen::Vector3d C = 0.5 * (x[e.a] + x[e.b]) - x[e.m];
    // g(u) = c0 + c1 u + c2 u^2 + c3 u^3 = (A + B u + C u^2) . (B + 2 C u)
    const double c0 = A.dot(B), c1 = B.dot(B) + 2.0 * A.dot(C), c2 = 3.0 * B.dot(C),
                 c3 = 2.0 * C.dot(C);
    auto g = [&](double u) { return c0 + u * (c1 + u * (c2 + u * c3)); };
    auto dist2 = [&](double u) { return (A + u * (B + u * C)).squaredNorm(); };
    // Break [-1, 1] where g' = c1 + 2 c2 u + 3 c3 u^2 vanishes; g is monotone between.
    std::array<double, 4> brk{-1.0, 1.0, 1.0, 1.0};
    int nb = 1;
    const double qa = 3.0 * c3, qb = 2.0 * c2, qc = c1;
    if (qa != 0.0) {
      const double disc = qb * qb - 4.0 * qa * qc;
      if (disc > 0.0) {
        const double sq = std::sqrt(disc);
        const double q = -0.5 * (qb + std::copysign(sq, qb));
        double r1 = q / qa, r2 = (q != 0.0) ? qc / q : r1;
        if (r1 > r2) std::swap(r1, r2);
        if (r1 > -1.0 && r1 < 1.0) brk[nb++] = r1;
        if (r2 > -1.0 && r2 < 1.0 && r2 != r1) brk[nb++] = r2;
      }
    } else if (qb != 0.0) {
      const double r1 = -qc / qb;
      if (r1 > -1.0 && r1 < 1.0) brk[nb++] = r1;
    }
    brk[nb++] = 1.0;
    auto consider = [&](double u) {
      const double d2 = dist2(u);
      if (d2 < best) {
        best = d2;
        r.s = e.along_s ? u : e.fixed;
        r.t = e.along_s ? e.fixed : u;
      }
    };
    consider(-1.0);
    consider(1.0);
    for (int k = 0; k + 1 < nb; ++k) {
      double lo = brk[k], hi = brk[k + 1];
      double glo = g(lo), ghi = g(hi);
      if (!(glo < 0.0 && ghi > 0.0)) continue;  // a minimum of |x - p|^2 needs g: - to +
      // g is monotone increasing on [lo, hi] (no root of g' inside): Newton
      // safeguarded by the bracket (a bisection step whenever Newton leaves
      // it) converges to the root to rounding in a few steps, where plain
      // bisection needs ~55.
      double u = 0.5 * (lo + hi);
      for (int it = 0; it < 200 && hi - lo > 1e-16; ++it) {
        const double gu = g(u);
        if (gu == 0.0) break;
        if (gu < 0.0) {
          lo = u;
        } else {
          hi = u;
        }
        const double dg = c1 + u * (2.0 * c2 + 3.0 * c3 * u);
        double un = (dg > 0.0) ? u - gu / dg : 0.5 * (lo + hi);
        if (!(un > lo && un < hi)) un = 0.5 * (lo + hi);
        const bool done = std::abs(un - u) <= 4.0 * std::numeric_limits<double>::epsilon();
        u = un;
        if (done) break;
      }
      consider(u);
    }
  }
  r.point = poly_point(face, r.s, r.t);
  r.normal = poly_normal(face, r.s, r.t);
  r.inside = false;
  return r;
}

std::array<Eigen::Vector3d, 8> equivalent_nodal_forces(double s, double t,
                                                       const Eigen::Vector3d& force) noexcept {
  const auto n = q8::shape(s, t);
  std::array<Eigen::Vector3d, 8> f;
  for (int i = 0; i < 8; ++i) f[i] = n[i] * force;
  return f;
}

}  // namespace trackbed::coupling
