#include "trackbed/coupling/quad8_face.hpp"

#include <fmt/format.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include "quad8_newton.hpp"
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

using detail::poly_frame;
using detail::poly_point;
using detail::PolyFrame;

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
  // Norm bounds of the derivatives over |s|, |t| <= L (the Newton iterates'
  // box): x_s = c1 + 2 s c3 + t c4 + 2 s t c6 + t^2 c7, x_t = c2 + s c4 +
  // 2 t c5 + s^2 c6 + 2 s t c7, x_ss = 2 c3 + 2 t c6, x_st = c4 + 2 s c6 + 2 t c7,
  // x_tt = 2 c5 + 2 s c7.
  constexpr double L = detail::kEnlarged;
  std::array<double, 8> n{};
  for (int k = 0; k < 8; ++k) n[k] = f.c[k].norm();
  const double xs = n[1] + 2.0 * L * n[3] + L * n[4] + 2.0 * L * L * n[6] + L * L * n[7];
  const double xt = n[2] + L * n[4] + 2.0 * L * n[5] + L * L * n[6] + 2.0 * L * L * n[7];
  const double xss = 2.0 * n[3] + 2.0 * L * n[6];
  const double xst = n[4] + 2.0 * L * n[6] + 2.0 * L * n[7];
  const double xtt = 2.0 * n[5] + 2.0 * L * n[7];
  f.curvature_bounds = {3.0 * xs * xss, 2.0 * xs * xst + xt * xss, 2.0 * xt * xst + xs * xtt,
                        3.0 * xt * xtt};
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

namespace {

Quad8ClosestPoint closest_point(const Quad8Polynomial& face, const Eigen::Vector3d& p,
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
  constexpr double kL = detail::kEnlarged;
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
  const double floor_length2 = detail::rounding_floor_length2(face, p);
  auto newton = [&](int iterations) {
    int at_enlarged_bound = 0;
    for (int it = 0; it < iterations; ++it) {
      const detail::NewtonStep step =
          detail::closest_point_iteration(face, p, options, floor_length2, s, t, last_xs, last_xt);
      have_last = true;
      if (step == detail::NewtonStep::Singular) return false;
      ++r.iterations;
      if (step == detail::NewtonStep::Converged) return true;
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
    if (!(have_last && r.s == s && r.t == t &&
          detail::unit_normal(face, last_xs, last_xt, r.normal)))
      r.normal = poly_normal(face, r.s, r.t);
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

}  // namespace

Quad8ClosestPoint quad8_closest_point(const Quad8Polynomial& face, const Eigen::Vector3d& p,
                                      const Quad8NewtonOptions& options,
                                      std::optional<Eigen::Vector2d> start) {
  return closest_point(face, p, options, start);
}

std::array<Eigen::Vector3d, 8> equivalent_nodal_forces(double s, double t,
                                                       const Eigen::Vector3d& force) noexcept {
  const auto n = q8::shape(s, t);
  std::array<Eigen::Vector3d, 8> f;
  for (int i = 0; i < 8; ++i) f[i] = n[i] * force;
  return f;
}

}  // namespace trackbed::coupling
