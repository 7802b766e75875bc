#include "trackbed/granular/polyhedron.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

extern "C" {
#include <libqhull_r/qhull_ra.h>
}

namespace trackbed::granular {

namespace {

// Orders a face's vertex indices counter-clockwise seen from outside (along
// +normal); Qhull gives facet vertices in no geometric order.
void order_face_loop(const std::vector<Eigen::Vector3d>& verts, PolyhedronFace& face) {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (int v : face.vertices) centre += verts[v];
  centre /= static_cast<double>(face.vertices.size());
  // In-plane basis (u, w) with u x w = normal.
  const Eigen::Vector3d helper =
      std::abs(face.normal.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d u = face.normal.cross(helper).normalized();
  const Eigen::Vector3d w = face.normal.cross(u);
  std::vector<std::pair<double, int>> keyed;
  keyed.reserve(face.vertices.size());
  for (int v : face.vertices) {
    const Eigen::Vector3d r = verts[v] - centre;
    keyed.emplace_back(std::atan2(r.dot(w), r.dot(u)), v);
  }
  std::sort(keyed.begin(), keyed.end());
  for (std::size_t i = 0; i < keyed.size(); ++i) face.vertices[i] = keyed[i].second;
}

}  // namespace

ConvexPolyhedron ConvexPolyhedron::hull(std::span<const Eigen::Vector3d> points) {
  if (points.size() < 4) {
    throw std::invalid_argument(fmt::format(
        "ConvexPolyhedron::hull: {} points given, a 3-D hull needs at least 4 (not coplanar)",
        points.size()));
  }
  std::vector<coordT> coords;
  coords.reserve(3 * points.size());
  for (const auto& p : points) {
    if (!p.allFinite()) {
      throw std::invalid_argument("ConvexPolyhedron::hull: a point is not finite (NaN or inf)");
    }
    coords.insert(coords.end(), {p.x(), p.y(), p.z()});
  }
  qhT qh_qh;
  qhT* qh = &qh_qh;
  // Qhull reports errors to errfile; keep the library quiet and turn the exit
  // code into an exception instead.
  std::FILE* quiet = std::fopen("/dev/null", "w");
  qh_zero(qh, quiet);
  char options[] = "qhull Qt";  // Qt: triangulated output, one plane per triangle
  const int exitcode = qh_new_qhull(qh, 3, static_cast<int>(points.size()), coords.data(), False,
                                    options, nullptr, quiet);
  ConvexPolyhedron poly;
  if (exitcode == 0) {
    std::unordered_map<int, int> remap;  // Qhull point id -> our vertex index
    facetT* facet;
    vertexT* vertex;
    vertexT** vertexp;
    FORALLfacets {
      PolyhedronFace face;
      face.normal = Eigen::Vector3d(facet->normal[0], facet->normal[1], facet->normal[2]);
      face.offset = -facet->offset;  // Qhull: n . x + offset = 0 on the plane
      FOREACHvertex_(facet->vertices) {
        const int id = qh_pointid(qh, vertex->point);
        auto [it, inserted] = remap.try_emplace(id, static_cast<int>(poly.vertices_.size()));
        if (inserted) poly.vertices_.push_back(points[static_cast<std::size_t>(id)]);
        face.vertices.push_back(it->second);
      }
      poly.faces_.push_back(std::move(face));
    }
  }
  qh_freeqhull(qh, !qh_ALL);
  int curlong = 0, totlong = 0;
  qh_memfreeshort(qh, &curlong, &totlong);
  if (quiet != nullptr) std::fclose(quiet);
  if (exitcode != 0) {
    throw std::invalid_argument(fmt::format(
        "ConvexPolyhedron::hull: Qhull failed (exit code {}); the points are probably coplanar "
        "or coincident: give at least 4 points spanning a volume",
        exitcode));
  }
  for (auto& face : poly.faces_) order_face_loop(poly.vertices_, face);
  // Deterministic face order independent of Qhull's internal lists: sort by
  // the smallest vertex id loop (rotated to start there).
  for (auto& face : poly.faces_) {
    std::rotate(face.vertices.begin(), std::min_element(face.vertices.begin(), face.vertices.end()),
                face.vertices.end());
  }
  std::sort(
      poly.faces_.begin(), poly.faces_.end(),
      [](const PolyhedronFace& l, const PolyhedronFace& r) { return l.vertices < r.vertices; });
  return poly;
}

double ConvexPolyhedron::volume() const {
  const Eigen::Vector3d o = vertices_.empty() ? Eigen::Vector3d::Zero() : vertices_.front();
  double v = 0.0;
  for (const auto& f : faces_) {
    for (std::size_t k = 1; k + 1 < f.vertices.size(); ++k) {
      const Eigen::Vector3d a = vertices_[f.vertices[0]] - o;
      const Eigen::Vector3d b = vertices_[f.vertices[k]] - o;
      const Eigen::Vector3d c = vertices_[f.vertices[k + 1]] - o;
      v += a.dot(b.cross(c)) / 6.0;
    }
  }
  return v;
}

Eigen::Vector3d ConvexPolyhedron::centroid() const {
  const Eigen::Vector3d o = vertices_.empty() ? Eigen::Vector3d::Zero() : vertices_.front();
  double v = 0.0;
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  for (const auto& f : faces_) {
    for (std::size_t k = 1; k + 1 < f.vertices.size(); ++k) {
      const Eigen::Vector3d a = vertices_[f.vertices[0]] - o;
      const Eigen::Vector3d b = vertices_[f.vertices[k]] - o;
      const Eigen::Vector3d c = vertices_[f.vertices[k + 1]] - o;
      const double dv = a.dot(b.cross(c)) / 6.0;
      v += dv;
      m += dv * (a + b + c) / 4.0;
    }
  }
  return o + m / v;
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> ConvexPolyhedron::bounding_box() const {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const auto& v : vertices_) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  return {lo, hi};
}

double ConvexPolyhedron::plane_distance(const Eigen::Vector3d& x) const {
  double d = -std::numeric_limits<double>::infinity();
  for (const auto& f : faces_) d = std::max(d, f.normal.dot(x) - f.offset);
  return d;
}

double ConvexPolyhedron::protrusion(const Eigen::Vector3d& centre, double radius) const {
  return std::max(0.0, plane_distance(centre) + radius);
}

ConvexPolyhedron ConvexPolyhedron::transformed(const Eigen::Matrix3d& rotation,
                                               const Eigen::Vector3d& translation) const {
  ConvexPolyhedron out = *this;
  for (auto& v : out.vertices_) v = rotation * v + translation;
  for (auto& f : out.faces_) {
    f.normal = rotation * f.normal;
    f.offset += f.normal.dot(translation);
  }
  return out;
}

ConvexPolyhedron random_convex_polyhedron(double a, double b, double c,
                                          const PolyhedronShapeParams& params, ShapeRandom& rng) {
  if (!(a > 0.0 && b > 0.0 && c > 0.0) || !std::isfinite(a * b * c)) {
    throw std::invalid_argument(fmt::format(
        "random_convex_polyhedron: sizes a, b, c must be positive and finite, got {}, {}, {} m", a,
        b, c));
  }
  if (params.points < 6) {
    throw std::invalid_argument(fmt::format(
        "random_convex_polyhedron: PolyhedronShapeParams::points = {} is too few; use >= 6 so "
        "the hull is a solid with extent in all three axes",
        params.points));
  }
  if (!(params.radial_noise >= 0.0 && params.radial_noise <= 0.9)) {
    throw std::invalid_argument(fmt::format(
        "random_convex_polyhedron: PolyhedronShapeParams::radial_noise = {} must be in [0, 0.9]",
        params.radial_noise));
  }
  const Eigen::Vector3d semi(0.5 * a, 0.5 * b, 0.5 * c);
  std::vector<Eigen::Vector3d> pts;
  for (int attempt = 0; attempt < 100; ++attempt) {
    pts.clear();
    for (int i = 0; i < params.points; ++i) {
      Eigen::Vector3d dir(rng.normal(), rng.normal(), rng.normal());
      const double n = dir.norm();
      if (n < 1e-12) {
        --i;
        continue;
      }
      const double s = 1.0 - params.radial_noise * rng.uniform();
      pts.push_back(s * semi.cwiseProduct(dir / n));
    }
    Eigen::Vector3d lo = pts.front(), hi = pts.front();
    for (const auto& p : pts) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
    const Eigen::Vector3d ext = hi - lo;
    // Too flat a sample along one axis would be blown up by the rescaling
    // below; draw again (rare with >= 6 points).
    if ((ext.array() < 0.3 * 2.0 * semi.array()).any()) continue;
    const Eigen::Vector3d centre = 0.5 * (lo + hi);
    const Eigen::Vector3d scale(a / ext.x(), b / ext.y(), c / ext.z());
    for (auto& p : pts) p = (p - centre).cwiseProduct(scale);
    return ConvexPolyhedron::hull(pts);
  }
  throw std::runtime_error(
      "random_convex_polyhedron: could not draw a non-degenerate point set in 100 attempts; "
      "increase PolyhedronShapeParams::points");
}

}  // namespace trackbed::granular
