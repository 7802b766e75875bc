// FeSurfaceBoundary's contact search: the face grid, the sphere pre-pass, the narrow phase.
#include "trackbed/coupling/fe_surface_boundary.hpp"

#include <fmt/format.h>
#include <omp.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <exception>
#include <stdexcept>
#include <string>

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

/// The error of a sphere with more faces within range than kMaxCandidates.
[[noreturn]] void throw_too_many_faces(const std::string& name, std::int32_t sphere,
                                       double radius) {
  throw std::runtime_error(fmt::format(
      "FeSurfaceBoundary '{}': more than {} faces within range of sphere {} (radius {} m); "
      "the faces are far smaller than the spheres, use a coarser face set",
      name, kMaxCandidates, sphere, radius));
}

}  // namespace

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
                                           std::vector<Record>& records, ThreadBuffer& buffer) {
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
      throw_too_many_faces(options_.name, i, r);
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
        throw_too_many_faces(options_.name, i, r);
      }
      outside[no++] = f;
      continue;
    }
    // Warm start from this sphere's last contact on the same face.
    const Quad8ClosestPoint cp =
        warm.face != f ? quad8_closest_point(face, c, interior, std::nullopt)
                       : quad8_closest_point(face, c, interior, Eigen::Vector2d(warm.s, warm.t));
    if (!cp.converged) ++buffer.unconverged;
    if (cp.inside) {
      any_inside = true;
      consider(f, cp);
    } else if (no < kMaxCandidates) {
      outside[no++] = f;
    } else {
      throw_too_many_faces(options_.name, i, r);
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
    buffers_[t].error = nullptr;
  }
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
  // The listed spheres of [first, last) (near_ ascends), in order.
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
  for (std::size_t k = k0; k < k1; ++k) {
    const std::int32_t *fa = nullptr, *fb = nullptr;
    if (!faces_of(k, near_[k], fa, fb)) continue;
    contacts_of_sphere(near_[k], fa, fb, spheres, range, out, buffer.records, buffer);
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
  }
  stats_.contacts = static_cast<std::int64_t>(records_.size());
}

}  // namespace trackbed::coupling
