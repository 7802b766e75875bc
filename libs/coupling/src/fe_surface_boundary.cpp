#include "trackbed/coupling/fe_surface_boundary.hpp"

#include <fmt/format.h>
#include <omp.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <istream>
#include <ostream>
#include <stdexcept>

#include "quad8_newton.hpp"
#include "trackbed/continuum/quad8.hpp"

namespace trackbed::coupling {
namespace {

namespace q8 = trackbed::continuum::quad8;

/// Candidates per sphere kept on the stack; more faces within range of one
/// sphere means faces far smaller than the spheres.
constexpr int kMaxCandidates = 16;

/// Spheres of a narrow phase from which it runs on all OpenMP threads.
constexpr std::size_t kParallelSpheres = 256;

/// Two contacts of one sphere with the surface count separately only if their
/// normals differ by more than this [rad] (15 degrees).
constexpr double kMultiContactAngle = 15.0 * 3.14159265358979323846 / 180.0;

struct Candidate {
  std::int32_t face;
  double s, t, gap;
  Eigen::Vector3d point, normal;
  bool inside;
};

double box_distance2(const Eigen::Vector3d& p, const Eigen::Vector3d& lo,
                     const Eigen::Vector3d& hi) noexcept {
  const Eigen::Vector3d d = (lo - p).cwiseMax(p - hi).cwiseMax(0.0);
  return d.squaredNorm();
}

constexpr char kStateMagic[8] = {'T', 'B', 'F', 'E', 'S', 'B', '0', '1'};

template <class T>
void put(std::ostream& out, const T& v) {
  out.write(reinterpret_cast<const char*>(&v), sizeof v);
}
template <class T>
void get(std::istream& in, T& v) {
  in.read(reinterpret_cast<char*>(&v), sizeof v);
}
void put_points(std::ostream& out, const std::vector<Eigen::Vector3d>& v) {
  put(out, static_cast<std::uint64_t>(v.size()));
  out.write(reinterpret_cast<const char*>(v.data()),
            static_cast<std::streamsize>(v.size() * sizeof(Eigen::Vector3d)));
}
void get_points(std::istream& in, std::vector<Eigen::Vector3d>& v, std::size_t expected,
                const std::string& name) {
  std::uint64_t n = 0;
  get(in, n);
  if (!in || n != expected) {
    throw std::runtime_error(fmt::format(
        "FeSurfaceBoundary '{}': saved state holds {} entries where this surface has {}; "
        "restore it onto the same FE face set",
        name, n, expected));
  }
  v.resize(expected);
  in.read(reinterpret_cast<char*>(v.data()),
          static_cast<std::streamsize>(expected * sizeof(Eigen::Vector3d)));
}

}  // namespace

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

void FeSurfaceBoundary::rebuild_grid(double reach) {
  built_min_ = box_min_;
  built_max_ = box_max_;
  built_reach_ = reach;
  const double grow = reach + margin_;
  Eigen::Vector3d lo = box_min_[0], hi = box_max_[0];
  double largest = 0.0;
  for (std::size_t f = 0; f < faces_.size(); ++f) {
    lo = lo.cwiseMin(box_min_[f]);
    hi = hi.cwiseMax(box_max_[f]);
    largest = std::max(largest, (box_max_[f] - box_min_[f]).maxCoeff() + 2.0 * grow);
  }
  lo.array() -= grow;
  hi.array() += grow;
  cell_ = options_.cell_size > 0.0 ? options_.cell_size : largest;
  // Keep the grid at most ~4 million cells whatever the cell size asked for.
  for (;;) {
    const Eigen::Vector3d extent = (hi - lo) / cell_;
    dims_ = (extent.array().floor() + 1.0).cast<int>().matrix();
    if (static_cast<double>(dims_.x()) * dims_.y() * dims_.z() <= 4.0e6) break;
    cell_ *= 1.5;
  }
  grid_origin_ = lo;
  const std::size_t cells = static_cast<std::size_t>(dims_.x()) * dims_.y() * dims_.z();
  cell_start_.assign(cells + 1, 0);
  auto cell_range = [&](std::size_t f, Eigen::Vector3i& a, Eigen::Vector3i& b) {
    const Eigen::Vector3d fl = (box_min_[f].array() - grow - grid_origin_.array()) / cell_;
    const Eigen::Vector3d fh = (box_max_[f].array() + grow - grid_origin_.array()) / cell_;
    a = fl.array().floor().cast<int>().max(0).min(dims_.array() - 1).matrix();
    b = fh.array().floor().cast<int>().max(0).min(dims_.array() - 1).matrix();
  };
  auto cell_index = [&](int i, int j, int k) {
    return (static_cast<std::size_t>(k) * dims_.y() + j) * dims_.x() + i;
  };
  Eigen::Vector3i a, b;
  for (std::size_t f = 0; f < faces_.size(); ++f) {
    cell_range(f, a, b);
    for (int k = a.z(); k <= b.z(); ++k)
      for (int j = a.y(); j <= b.y(); ++j)
        for (int i = a.x(); i <= b.x(); ++i) ++cell_start_[cell_index(i, j, k) + 1];
  }
  for (std::size_t c = 0; c < cells; ++c) cell_start_[c + 1] += cell_start_[c];
  cell_faces_.assign(cell_start_[cells], 0);
  std::vector<std::int32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (std::size_t f = 0; f < faces_.size(); ++f) {
    cell_range(f, a, b);
    for (int k = a.z(); k <= b.z(); ++k)
      for (int j = a.y(); j <= b.y(); ++j)
        for (int i = a.x(); i <= b.x(); ++i)
          cell_faces_[fill[cell_index(i, j, k)]++] = static_cast<std::int32_t>(f);
  }
  grid_valid_ = true;
  ++stats_.rebuilds;
}

bool FeSurfaceBoundary::projects_outside(std::int32_t f, const Eigen::Vector3d& c) const {
  const Quad8Nodes& x = face_poly_[f].nodes;
  const Eigen::Vector3d* en = edge_normal_.data() + 4 * static_cast<std::size_t>(f);
  for (int e = 0; e < 4; ++e) {
    // Signed distance of the centre from edge e within the plane, inwards > 0.
    if (!(en[e].dot(c - x[e]) >= -face_slack_[f])) return true;
  }
  return false;
}

void FeSurfaceBoundary::contacts_of_sphere(std::int32_t i, const std::int32_t* faces,
                                           const std::int32_t* faces_end,
                                           const granular::SphereView& spheres, double range,
                                           std::vector<granular::BoundaryContact>& contacts,
                                           std::vector<Record>& records, ThreadBuffer& buffer,
                                           const detail::FirstIteration* first) {
  const Eigen::Vector3d& c = spheres.position[i];
  const double r = spheres.radius[i];
  const WarmStart warm = warm_[static_cast<std::size_t>(i)];
  std::array<Candidate, kMaxCandidates> cand;
  int nc = 0;
  // Pass 1: faces the centre projects into (no edge search). Pass 2, only if
  // none did: the full closest point (edges and corners) of the faces in range.
  std::array<std::int32_t, kMaxCandidates> outside{};
  int no = 0;
  bool any_inside = false;  // some face holds the centre's foot point (in range or not)
  Quad8NewtonOptions interior = options_.newton;
  interior.interior_only = true;
  // A face folded by large FE deformation must not stop the run: its contact
  // then uses the nearest point Newton found, and the event is counted.
  interior.throw_on_failure = false;
  // Warm-started Newton converges in a few iterations; a face where it does
  // not is folded, and 20 (+ 40 after the sampled restart) bound the cost.
  interior.max_iterations = std::min(interior.max_iterations, 20);
  auto consider = [&](std::int32_t f, const Quad8ClosestPoint& cp) {
    const Eigen::Vector3d d = c - cp.point;
    const double sd = d.dot(cp.normal);
    Eigen::Vector3d normal = cp.normal;
    double dist = sd;
    if (!cp.inside) {
      // Closest point on an edge or corner: only from the front side; the
      // contact normal runs from that point to the centre.
      if (!(sd > 0.0)) return;
      dist = d.norm();
      normal = d / dist;
    }
    // A centre more than a radius behind the surface has passed through it:
    // that is no contact with this face (it may be one with the far side).
    if (dist < -r) return;
    const double gap = dist - r;
    if (gap > range) return;
    if (nc == kMaxCandidates) {
      throw std::runtime_error(fmt::format(
          "FeSurfaceBoundary '{}': more than {} faces within range of sphere {} (radius {} m); "
          "the faces are far smaller than the spheres, use a coarser face set",
          options_.name, kMaxCandidates, i, r));
    }
    cand[nc++] = Candidate{f, cp.s, cp.t, gap, cp.point, normal, cp.inside};
  };
  for (const std::int32_t* fp = faces; fp != faces_end; ++fp) {
    const std::int32_t f = *fp;
    if (box_distance2(c, box_min_[f], box_max_[f]) > (r + range) * (r + range)) continue;
    const Quad8Polynomial& face = face_poly_[f];
    ++buffer.tests;
    // Cheap screen: the centre, projected along the corner-plane normal, lies
    // clearly outside the corner quad (by more than the bulge of the curved
    // face plus 5% of its size): it cannot project into the face. Skipped for
    // the face of the sphere's last contact, where it almost always still is:
    // the screen only rejects faces that Newton would report as outside.
    if (warm.face != f && projects_outside(f, c)) {
      if (no == kMaxCandidates) {
        throw std::runtime_error(fmt::format(
            "FeSurfaceBoundary '{}': more than {} faces within range of sphere {} (radius {} "
            "m); the faces are far smaller than the spheres, use a coarser face set",
            options_.name, kMaxCandidates, i, r));
      }
      outside[no++] = f;
      continue;
    }
    // Warm start from this sphere's last contact on the same face (resumed
    // after the first iteration when the batch ran it).
    const Quad8ClosestPoint cp =
        warm.face != f ? quad8_closest_point(face, c, interior, std::nullopt)
        : first != nullptr
            ? detail::closest_point_after(face, c, interior, Eigen::Vector2d(warm.s, warm.t),
                                          *first)
            : quad8_closest_point(face, c, interior, Eigen::Vector2d(warm.s, warm.t));
    if (!cp.converged) ++buffer.unconverged;
    if (cp.inside) {
      any_inside = true;
      consider(f, cp);
    } else if (no < kMaxCandidates) {
      outside[no++] = f;
    } else {
      throw std::runtime_error(fmt::format(
          "FeSurfaceBoundary '{}': more than {} faces within range of sphere {} (radius {} m); "
          "the faces are far smaller than the spheres, use a coarser face set",
          options_.name, kMaxCandidates, i, r));
    }
  }
  if (!any_inside) {
    for (int k = 0; k < no; ++k) {
      const std::int32_t f = outside[k];
      Quad8NewtonOptions full = options_.newton;
      full.throw_on_failure = false;
      const Quad8ClosestPoint cp = quad8_closest_point(face_poly_[f], c, full, std::nullopt);
      if (!cp.converged) ++buffer.unconverged;
      consider(f, cp);
    }
  }
  // No contact: the warm start stays as it was (a sphere's warm state must
  // not depend on whether it was visited, see find_contacts' cached list).
  if (nc == 0) return;
  std::sort(cand.begin(), cand.begin() + nc, [](const Candidate& a, const Candidate& b) {
    return a.gap < b.gap || (a.gap == b.gap && a.face < b.face);
  });
  // The nearest contact always counts. A further one only if it is interior
  // and its normal differs by more than kMultiContactAngle from every accepted
  // one: then the surface has a real valley at the sphere's scale and the
  // sphere touches both flanks. Nearly coplanar candidates (a shared edge or
  // node, or the dimple a loaded node makes) are one Hertz contact, which would
  // otherwise be counted once per face.
  static const double cos_limit = std::cos(kMultiContactAngle);
  std::array<int, kMaxCandidates> accepted{};
  int na = 0;
  for (int k = 0; k < nc; ++k) {
    if (na > 0) {
      if (!cand[k].inside) continue;
      bool distinct = true;
      for (int a = 0; a < na && distinct; ++a) {
        distinct = cand[accepted[a]].normal.dot(cand[k].normal) < cos_limit;
      }
      if (!distinct) continue;
    }
    accepted[na++] = k;
  }
  // Output sorted by (sphere, feature): the nearest first (feature 0), then by face.
  std::sort(accepted.begin() + 1, accepted.begin() + na,
            [&](int x, int y) { return cand[x].face < cand[y].face; });
  {
    const Candidate& nearest = cand[accepted[0]];
    warm_[static_cast<std::size_t>(i)] =
        WarmStart{nearest.s, nearest.t, nearest.inside ? nearest.face : -1};
  }
  for (int a = 0; a < na; ++a) {
    const Candidate& cd = cand[accepted[a]];
    // The nearest contact of a sphere keeps one history key across face
    // changes (the surface is smooth across faces); extra ones are keyed by face.
    emit_contact(i, (a == 0) ? 0 : 1 + static_cast<std::int64_t>(cd.face), cd.face, cd.s, cd.t,
                 cd.point, cd.normal, cd.gap, contacts, records);
  }
}

void FeSurfaceBoundary::emit_contact(std::int32_t i, std::int64_t feature, std::int32_t face,
                                     double s, double t, const Eigen::Vector3d& point,
                                     const Eigen::Vector3d& normal, double gap,
                                     std::vector<granular::BoundaryContact>& contacts,
                                     std::vector<Record>& records) const {
  // Held faces are at rest once begin_step has placed them (v_ = 0).
  Eigen::Vector3d vel = Eigen::Vector3d::Zero();
  if (!(options_.motion == FaceMotion::Held && held_geometry_)) {
    const auto n = q8::shape(s, t);
    const auto& nd = faces_[face].nodes;
    for (int m = 0; m < 8; ++m) vel += n[m] * v_[nd[m]];
  }
  granular::BoundaryContact bc;
  bc.sphere = i;
  bc.feature = feature;
  bc.point = point;
  bc.normal = normal;
  bc.gap = gap;
  bc.velocity = vel;
  contacts.push_back(bc);
  records.push_back(Record{i, feature, face, s, t});
}

void FeSurfaceBoundary::prepare_contacts(const granular::SphereView& spheres, double range,
                                         int parts) {
  const std::size_t n = spheres.position.size();
  if (spheres.radius.size() != n) {
    throw std::invalid_argument(fmt::format(
        "FeSurfaceBoundary::find_contacts: {} positions but {} radii", n, spheres.radius.size()));
  }
  if (!(range >= 0.0)) {
    throw std::invalid_argument(
        fmt::format("FeSurfaceBoundary::find_contacts: range must be >= 0, got {}", range));
  }
  records_.clear();
  stats_.narrow_phase_tests = 0;
  stats_.contacts = 0;
  parts_ = std::max(parts, 1);
  if (buffers_.size() < static_cast<std::size_t>(parts_)) buffers_.resize(parts_);
  for (int t = 0; t < parts_; ++t) {
    buffers_[t].contacts.clear();
    buffers_[t].records.clear();
    buffers_[t].tests = 0;
    buffers_[t].unconverged = 0;
    buffers_[t].settled = 0;
    buffers_[t].error = nullptr;
  }
  batch_settled_ = 0;
  if (n == 0) {
    near_.clear();
    near_epoch_ = 0;
    return;
  }
  // The engine keeps the largest radius; else four running maxima (independent
  // dependency chains, vectorisable): this scan of all radii would be serial
  // work of every step.
  double r_max = spheres.max_radius;
  if (!(r_max > 0.0)) {
    std::array<double, 4> m{0.0, 0.0, 0.0, 0.0};
    const double* rad = spheres.radius.data();
    std::size_t k = 0;
    for (; k + 4 <= n; k += 4)
      for (int j = 0; j < 4; ++j) m[j] = rad[k + j] > m[j] ? rad[k + j] : m[j];
    for (; k < n; ++k) m[0] = rad[k] > m[0] ? rad[k] : m[0];
    r_max = std::max(std::max(m[0], m[1]), std::max(m[2], m[3]));
  }
  // With a neighbour epoch, the grid reaches half a skin farther, so that the
  // spheres found near faces at the epoch's start stay a superset of those in
  // range until the epoch ends (no sphere moves more than skin / 2 in it).
  const bool epoch_known = spheres.epoch != 0 && spheres.skin > 0.0;
  const double reach = r_max + range + (epoch_known ? 0.5 * spheres.skin : 0.0);
  if (!grid_valid_ || reach > built_reach_) rebuild_grid(reach);
  if (warm_.size() != n) warm_.assign(n, WarmStart{});

  // Serial pre-pass: the spheres whose centre lies in a grid cell holding
  // faces (in a ballast bed, the bottom layer only), ascending; the narrow
  // phase (find_contacts_in) runs over those of a sphere range.
  const bool reuse_near = epoch_known && spheres.epoch == near_epoch_ &&
                          near_grid_version_ == stats_.rebuilds && near_count_ == n &&
                          r_max <= near_r_max_ && range <= near_range_;
  if (!reuse_near) {
    near_epoch_ = epoch_known ? spheres.epoch : 0;
    near_grid_version_ = stats_.rebuilds;
    near_count_ = n;
    near_r_max_ = r_max;
    near_range_ = range;
    near_.clear();
    near_faces_.clear();
    near_face_start_.assign(1, 0);
  }
  // Gap bound of the epoch (exact skip): until the epoch or the grid changes,
  // a sphere is within skin / 2 of its centre c0 now, and every face box within
  // its box at the grid build grown by the margin (else begin_step invalidates
  // the grid). A sphere whose c0 lies farther than r_max + range + skin / 2
  // from all those grown boxes therefore fails the box test of
  // contacts_of_sphere for every face at every step of the epoch: it is not
  // listed. Without a known epoch each call lists the cell test only.
  const bool gap_filter = epoch_known && options_.epoch_gap_filter;
  const double keep = r_max + range + 0.5 * (epoch_known ? spheres.skin : 0.0);
  for (std::size_t i = 0; i < n && !reuse_near; ++i) {
    const Eigen::Vector3d& c = spheres.position[i];
    const Eigen::Vector3d rel = (c - grid_origin_) / cell_;
    if ((rel.array() < 0.0).any() || (rel.array() >= dims_.cast<double>().array()).any()) continue;
    const std::size_t cell =
        (static_cast<std::size_t>(rel.z()) * dims_.y() + static_cast<std::size_t>(rel.y())) *
            dims_.x() +
        static_cast<std::size_t>(rel.x());
    bool near = cell_start_[cell + 1] > cell_start_[cell];
    if (near && gap_filter) {
      // The same bound per face: the faces listed here are all that the sphere
      // can reach in the epoch (from whichever cell it is in then: the grid
      // registers a face in every cell within reach + margin of its build box).
      const std::size_t first = near_faces_.size();
      for (std::int32_t k = cell_start_[cell]; k < cell_start_[cell + 1]; ++k) {
        const std::int32_t f = cell_faces_[k];
        const Eigen::Vector3d lo = built_min_[f].array() - margin_;
        const Eigen::Vector3d hi = built_max_[f].array() + margin_;
        if (box_distance2(c, lo, hi) <= keep * keep) near_faces_.push_back(f);
      }
      near = near_faces_.size() > first;
      if (near) near_face_start_.push_back(static_cast<std::int32_t>(near_faces_.size()));
    }
    if (near) near_.push_back(static_cast<std::int32_t>(i));
  }
  // Per-sphere face lists of the epoch (with the gap filter), else the faces of
  // the cell the sphere is in now.
  listed_faces_ = near_face_start_.size() == near_.size() + 1 && !near_.empty() &&
                  near_face_start_.back() == static_cast<std::int32_t>(near_faces_.size());
}

void FeSurfaceBoundary::find_contacts_in(const granular::SphereView& spheres, double range,
                                         int part, std::int32_t first, std::int32_t last,
                                         std::vector<granular::BoundaryContact>& out) {
  // The listed spheres of [first, last) (near_ ascends), in order, in batches.
  // In a bed at rest almost every sphere touches only the face of its last
  // contact, where one warm-started Newton iteration settles it. A batch first
  // finds those spheres (pass A) and runs that iteration for all of them in one
  // tight loop (pass B: independent solves that the CPU overlaps, where one
  // sphere's whole narrow phase after another is one long dependency chain).
  // Pass C then emits, in sphere order, the contacts of those settled by it and
  // runs the full narrow phase for the others, resumed after that iteration.
  // The arithmetic is quad8_closest_point's, so the contacts are those of the
  // full narrow phase, bit for bit.
  ThreadBuffer& buffer = buffers_[static_cast<std::size_t>(part)];
  const auto k0 =
      static_cast<std::size_t>(std::lower_bound(near_.begin(), near_.end(), first) - near_.begin());
  const auto k1 = static_cast<std::size_t>(
      std::lower_bound(near_.begin() + static_cast<std::ptrdiff_t>(k0), near_.end(), last) -
      near_.begin());
  const std::int32_t* const cell_faces = cell_faces_.data();
  // The faces to test for listed sphere k (false: its cell lies off the grid).
  auto faces_of = [&](std::size_t k, std::int32_t i, const std::int32_t*& fa,
                      const std::int32_t*& fb) {
    if (listed_faces_) {
      fa = near_faces_.data() + near_face_start_[k];
      fb = near_faces_.data() + near_face_start_[k + 1];
      return true;
    }
    const Eigen::Vector3d rel = (spheres.position[i] - grid_origin_) / cell_;
    const Eigen::Vector3d fl = rel.array().floor();
    if ((fl.array() < 0.0).any() || (fl.array() >= dims_.cast<double>().array()).any())
      return false;
    const std::size_t cell =
        (static_cast<std::size_t>(fl.z()) * dims_.y() + static_cast<std::size_t>(fl.y())) *
            dims_.x() +
        static_cast<std::size_t>(fl.x());
    fa = cell_faces + cell_start_[cell];
    fb = cell_faces + cell_start_[cell + 1];
    return true;
  };
  struct Settling {  // a sphere of the batch whose first iteration pass B runs
    std::size_t k;
    std::int32_t face;
    int tests;  // faces in box range
    detail::FirstIteration first;
  };
  constexpr std::size_t kBatch = 32;
  std::array<Settling, kBatch> batch;
  const bool batches = options_.settle_in_batches && options_.newton.max_iterations >= 1;
  for (std::size_t b0 = k0; b0 < k1; b0 += kBatch) {
    const std::size_t b1 = std::min(k1, b0 + kBatch);
    // A: the spheres within box range of the face of their last contact and of
    // none other that the centre may project into (contacts_of_sphere would
    // solve only that face: the others wait for the edge search, which an
    // interior solution makes unnecessary).
    std::size_t nb = 0;
    for (std::size_t k = b0; k < b1 && batches; ++k) {
      const std::int32_t i = near_[k];
      const WarmStart& warm = warm_[static_cast<std::size_t>(i)];
      if (warm.face < 0) continue;
      const std::int32_t *fa = nullptr, *fb = nullptr;
      if (!faces_of(k, i, fa, fb)) continue;
      const Eigen::Vector3d& c = spheres.position[i];
      const double reach = spheres.radius[i] + range;
      int in_range = 0;
      bool warm_in_range = false, other = false;
      for (const std::int32_t* fp = fa; fp != fb && !other; ++fp) {
        if (box_distance2(c, box_min_[*fp], box_max_[*fp]) > reach * reach) continue;
        ++in_range;
        if (*fp == warm.face)
          warm_in_range = true;
        else
          other = !projects_outside(*fp, c);
      }
      if (!warm_in_range || other || in_range > kMaxCandidates) continue;
      Settling& st = batch[nb++];
      st.k = k;
      st.tests = in_range;
      st.face = warm.face;
      st.first.s = std::clamp(warm.s, -detail::kEnlarged, detail::kEnlarged);
      st.first.t = std::clamp(warm.t, -detail::kEnlarged, detail::kEnlarged);
    }
    // B: the first Newton iteration of their warm-started solves, two at a
    // time (a lane off the common path, and an odd last one, alone).
    auto iterate = [&](Settling& st) {
      const Eigen::Vector3d& c = spheres.position[near_[st.k]];
      const Quad8Polynomial& face = face_poly_[st.face];
      st.first.step = detail::closest_point_iteration(
          face, c, options_.newton, detail::rounding_floor_length2(face, c), st.first.s, st.first.t,
          st.first.xs, st.first.xt);
    };
    std::size_t q2 = 0;
    for (; q2 + 2 <= nb; q2 += 2) {
      Settling* pair[2] = {&batch[q2], &batch[q2 + 1]};
      const Quad8Polynomial* faces2[2] = {&face_poly_[pair[0]->face], &face_poly_[pair[1]->face]};
      const Eigen::Vector3d* centres[2] = {&spheres.position[near_[pair[0]->k]],
                                           &spheres.position[near_[pair[1]->k]]};
      const double floor2[2] = {detail::rounding_floor_length2(*faces2[0], *centres[0]),
                                detail::rounding_floor_length2(*faces2[1], *centres[1])};
      double s2[2] = {pair[0]->first.s, pair[1]->first.s};
      double t2[2] = {pair[0]->first.t, pair[1]->first.t};
      Eigen::Vector3d xs2[2], xt2[2];
      bool done[2];
      detail::closest_point_iteration_pair(faces2, centres, options_.newton, floor2, s2, t2, xs2,
                                           xt2, done);
      for (int l = 0; l < 2; ++l) {
        if (!done[l]) {
          iterate(*pair[l]);
          continue;
        }
        detail::FirstIteration& it = pair[l]->first;
        it.step = detail::NewtonStep::Converged;
        it.s = s2[l];
        it.t = t2[l];
        it.xs = xs2[l];
        it.xt = xt2[l];
      }
    }
    if (q2 < nb) iterate(batch[q2]);
    // C: in sphere order, the contacts of the spheres settled in B (where
    // quad8_closest_point would accept its first iterate, with the tangents
    // there, and contacts_of_sphere its one interior candidate), the full
    // narrow phase for the rest.
    std::size_t q = 0;
    for (std::size_t k = b0; k < b1; ++k) {
      const std::int32_t i = near_[k];
      const detail::FirstIteration* resume = nullptr;
      if (q < nb && batch[q].k == k) {
        const Settling& st = batch[q++];
        const detail::FirstIteration& it = st.first;
        Eigen::Vector3d normal;
        if (it.step == detail::NewtonStep::Converged && std::abs(it.s) <= 1.0 &&
            std::abs(it.t) <= 1.0 &&
            detail::unit_normal(face_poly_[st.face], it.xs, it.xt, normal)) {
          buffer.tests += st.tests;
          const Eigen::Vector3d& c = spheres.position[i];
          const double r = spheres.radius[i];
          const Eigen::Vector3d point = detail::poly_point(face_poly_[st.face], it.s, it.t);
          const double dist = (c - point).dot(normal);
          const double gap = dist - r;
          // No contact (passed through, or out of range): the warm start stays.
          if (dist < -r || gap > range) continue;
          warm_[static_cast<std::size_t>(i)] = WarmStart{it.s, it.t, st.face};
          emit_contact(i, 0, st.face, it.s, it.t, point, normal, gap, out, buffer.records);
          ++buffer.settled;
          continue;
        }
        resume = &it;
      }
      const std::int32_t *fa = nullptr, *fb = nullptr;
      if (!faces_of(k, i, fa, fb)) continue;
      contacts_of_sphere(i, fa, fb, spheres, range, out, buffer.records, buffer, resume);
    }
  }
}

void FeSurfaceBoundary::find_contacts(const granular::SphereView& spheres, double range,
                                      std::vector<granular::BoundaryContact>& out) {
  // Its own parallel region: the listed spheres in contiguous chunks per thread,
  // concatenated in thread order (the output is in sphere order whatever the
  // thread count). A sphere's narrow phase costs 0.06-0.2 us (a batched
  // warm-started Newton iteration, or two solves): from a few hundred spheres
  // on, the split beats the fork.
  const int max_threads = std::max(1, omp_get_max_threads());
  prepare_contacts(spheres, range, max_threads);
  const std::size_t nn = near_.size();
  const auto n = static_cast<std::int32_t>(spheres.position.size());
  const int threads = nn >= kParallelSpheres ? max_threads : 1;
#pragma omp parallel num_threads(threads) if (threads > 1)
  {
    const int t = omp_get_thread_num();
    const int nt = omp_get_num_threads();
    const std::size_t begin = nn * t / nt, end = nn * (t + 1) / nt;
    const std::int32_t first = begin < nn ? near_[begin] : n;
    const std::int32_t last = end < nn ? near_[end] : n;
    ThreadBuffer& buffer = buffers_[t];
    // The first chunk goes straight to the output (it comes first in it).
    try {
      find_contacts_in(spheres, range, t, first, last, t == 0 ? out : buffer.contacts);
    } catch (...) {
      buffer.error = std::current_exception();
    }
  }
  for (int t = 0; t < threads; ++t) {
    if (buffers_[t].error) std::rethrow_exception(buffers_[t].error);
  }
  for (int t = 0; t < threads; ++t) {
    if (t > 0) out.insert(out.end(), buffers_[t].contacts.begin(), buffers_[t].contacts.end());
    records_.insert(records_.end(), buffers_[t].records.begin(), buffers_[t].records.end());
    stats_.narrow_phase_tests += buffers_[t].tests;
    stats_.unconverged += buffers_[t].unconverged;
    batch_settled_ += buffers_[t].settled;
  }
  stats_.contacts = static_cast<std::int64_t>(records_.size());
}

void FeSurfaceBoundary::accumulate(std::span<const Record> records,
                                   std::span<const granular::BoundaryContact> contacts,
                                   std::span<const Eigen::Vector3d> force, ForceSums& sums) const {
  if (force.size() != contacts.size() || contacts.size() > records.size()) {
    throw std::invalid_argument(fmt::format(
        "FeSurfaceBoundary::apply_contact_forces: got {} contacts and {} forces, but the last "
        "find_contacts returned {} contacts; pass those (or a subset of them), one force each",
        contacts.size(), force.size(), records.size()));
  }
  sums.nodal.assign(step_nodal_.size(), Eigen::Vector3d::Zero());
  sums.force.setZero();
  sums.moment.setZero();
  sums.work = 0.0;
  // The engine may drop contacts (no overlap) and reorder them by (sphere,
  // feature); the records are sorted by that key, so each contact is looked up.
  // The engine passes them in that order (a subset): the record after the
  // last match is tried first, the binary search only when it does not match.
  auto next = records.begin();
  for (std::size_t k = 0; k < contacts.size(); ++k) {
    const auto key = std::make_pair(contacts[k].sphere, contacts[k].feature);
    auto it = next;
    while (it != records.end() && std::make_pair(it->sphere, it->feature) < key && it - next < 4)
      ++it;
    if (it == records.end() || it->sphere != key.first || it->feature != key.second) {
      it = std::lower_bound(records.begin(), records.end(), key,
                            [](const Record& r, const std::pair<std::int32_t, std::int64_t>& kk) {
                              return std::make_pair(r.sphere, r.feature) < kk;
                            });
    }
    if (it == records.end() || it->sphere != key.first || it->feature != key.second) {
      throw std::invalid_argument(fmt::format(
          "FeSurfaceBoundary::apply_contact_forces: contact {} (sphere {}, feature {}) was not "
          "returned by the last find_contacts; pass the contacts it returned",
          k, key.first, key.second));
    }
    next = it + 1;
    const Record& rec = *it;
    const Eigen::Vector3d& f = force[k];
    const auto n = q8::shape(rec.s, rec.t);
    const auto& nd = faces_[rec.face].nodes;
    // Eqs (12)-(18): F_i = N_i(s, t) F, summed over the call's contacts in
    // contact order.
    for (int m = 0; m < 8; ++m) sums.nodal[nd[m]] += n[m] * f;
    sums.force += f;
    sums.moment += contacts[k].point.cross(f);
    sums.work += f.dot(contacts[k].velocity) * dt_;
  }
}

void FeSurfaceBoundary::fold(const ForceSums& sums) {
  // The window's impulses take the call's sums times dt: one multiply per node
  // instead of one per contact and node.
  for (std::size_t i = 0; i < sums.nodal.size(); ++i) {
    step_nodal_[i] += sums.nodal[i];
    impulse_[i] += dt_ * sums.nodal[i];
  }
  step_force_ += sums.force;
  step_moment_ += sums.moment;
  force_impulse_ += dt_ * sums.force;
  moment_impulse_ += dt_ * sums.moment;
  window_dem_work_ += sums.work;
  total_dem_work_ += sums.work;
}

void FeSurfaceBoundary::apply_contact_forces(std::span<const granular::BoundaryContact> contacts,
                                             std::span<const Eigen::Vector3d> force) {
  accumulate(records_, contacts, force, call_sums_);
  fold(call_sums_);
}

void FeSurfaceBoundary::apply_contact_forces_in(int part,
                                                std::span<const granular::BoundaryContact> contacts,
                                                std::span<const Eigen::Vector3d> force) {
  ThreadBuffer& buffer = buffers_[static_cast<std::size_t>(part)];
  accumulate(buffer.records, contacts, force, buffer.sums);
}

void FeSurfaceBoundary::finish_contact_forces() {
  // The parts in order, each as one apply_contact_forces call.
  for (int t = 0; t < parts_; ++t) {
    const ThreadBuffer& buffer = buffers_[static_cast<std::size_t>(t)];
    fold(buffer.sums);
    stats_.narrow_phase_tests += buffer.tests;
    stats_.unconverged += buffer.unconverged;
    stats_.contacts += static_cast<std::int64_t>(buffer.records.size());
    batch_settled_ += buffer.settled;
  }
}

void FeSurfaceBoundary::end_step(double /*time*/, double dt) { window_ += dt; }

void FeSurfaceBoundary::save_state(std::ostream& out) const {
  out.write(kStateMagic, sizeof kStateMagic);
  put(out, static_cast<std::uint64_t>(faces_.size()));
  for (const auto* v : {&u_prev_, &u_cur_, &v_prev_, &v_cur_, &x_, &v_, &impulse_, &handed_,
                        &step_nodal_, &average_})
    put_points(out, *v);
  put(out, t_prev_);
  put(out, t_cur_);
  put(out, dt_);
  put(out, window_);
  put(out, force_impulse_);
  put(out, moment_impulse_);
  put(out, window_dem_work_);
  put(out, total_dem_work_);
  put(out, step_force_);
  put(out, step_moment_);
  put(out, stats_);
  // The warm starts as three arrays (faces, s, t): the stream of TBFESB01.
  put(out, static_cast<std::uint64_t>(warm_.size()));
  for (const WarmStart& w : warm_) put(out, w.face);
  for (const WarmStart& w : warm_) put(out, w.s);
  for (const WarmStart& w : warm_) put(out, w.t);
  const std::uint8_t valid = grid_valid_ ? 1 : 0;
  put(out, valid);
  put(out, built_reach_);
  if (grid_valid_) {
    put_points(out, built_min_);
    put_points(out, built_max_);
  }
}

void FeSurfaceBoundary::load_state(std::istream& in) {
  char magic[sizeof kStateMagic];
  in.read(magic, sizeof magic);
  if (!in || std::memcmp(magic, kStateMagic, sizeof magic) != 0) {
    throw std::runtime_error(fmt::format(
        "FeSurfaceBoundary '{}': the saved state is not an FE-surface state (bad magic); the "
        "checkpoint belongs to another model",
        options_.name));
  }
  std::uint64_t nf = 0;
  get(in, nf);
  if (nf != faces_.size()) {
    throw std::runtime_error(
        fmt::format("FeSurfaceBoundary '{}': saved state has {} faces, this surface {}",
                    options_.name, nf, faces_.size()));
  }
  const std::size_t n = x_.size();
  for (auto* v : {&u_prev_, &u_cur_, &v_prev_, &v_cur_, &x_, &v_, &impulse_, &handed_, &step_nodal_,
                  &average_})
    get_points(in, *v, n, options_.name);
  get(in, t_prev_);
  get(in, t_cur_);
  get(in, dt_);
  get(in, window_);
  get(in, force_impulse_);
  get(in, moment_impulse_);
  get(in, window_dem_work_);
  get(in, total_dem_work_);
  get(in, step_force_);
  get(in, step_moment_);
  FeSurfaceStats stats;
  get(in, stats);
  std::uint64_t nw = 0;
  get(in, nw);
  if (!in || nw > (std::uint64_t{1} << 32)) {
    throw std::runtime_error(
        fmt::format("FeSurfaceBoundary '{}': truncated saved state", options_.name));
  }
  warm_.assign(nw, WarmStart{});
  for (WarmStart& w : warm_) get(in, w.face);
  for (WarmStart& w : warm_) get(in, w.s);
  for (WarmStart& w : warm_) get(in, w.t);
  std::uint8_t valid = 0;
  get(in, valid);
  double reach = -1.0;
  get(in, reach);
  grid_valid_ = false;
  if (valid != 0) {
    // Rebuild the grid as it was built (same boxes, same reach), so that the
    // rebuild decisions of the continuation are those of the uninterrupted run.
    get_points(in, box_min_, faces_.size(), options_.name);
    get_points(in, box_max_, faces_.size(), options_.name);
    rebuild_grid(reach);
  }
  if (!in) {
    throw std::runtime_error(
        fmt::format("FeSurfaceBoundary '{}': truncated saved state", options_.name));
  }
  update_face_boxes();  // the boxes of the restored geometry x_
  held_geometry_ = false;
  stats_ = stats;
  near_epoch_ = 0;  // the candidate list is rebuilt at the next find_contacts
  // The restored FE state already carries the last hand-off's forces.
  surface_.restore_nodal_forces(handed_);
}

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

std::vector<Eigen::Vector3d> FeSurfaceBoundary::averaged_nodal_forces() const {
  std::vector<Eigen::Vector3d> avg(impulse_.size(), Eigen::Vector3d::Zero());
  if (window_ > 0.0) {
    for (std::size_t i = 0; i < impulse_.size(); ++i) avg[i] = impulse_[i] / window_;
  }
  return avg;
}

InterfaceTransfer FeSurfaceBoundary::hand_off_nodal_forces() {
  average_ = averaged_nodal_forces();
  if (options_.fe_load == FeLoadSampling::Trapezoidal) {
    // dt (f_n + f_{n+1}) / 2 = dt F_avg: the FE step's impulse is the window's.
    for (std::size_t i = 0; i < handed_.size(); ++i) handed_[i] = 2.0 * average_[i] - handed_[i];
  } else {
    handed_ = average_;
  }
  surface_.set_nodal_forces(handed_);
  InterfaceTransfer tr;
  tr.window = window_;
  for (const auto& f : average_) tr.force += f;
  if (window_ > 0.0) tr.moment = moment_impulse_ / window_;
  tr.dem_work = window_dem_work_;
  std::fill(impulse_.begin(), impulse_.end(), Eigen::Vector3d::Zero());
  window_ = 0.0;
  force_impulse_.setZero();
  moment_impulse_.setZero();
  window_dem_work_ = 0.0;
  return tr;
}

}  // namespace trackbed::coupling
