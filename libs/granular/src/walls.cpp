#include "trackbed/granular/walls.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <istream>
#include <map>
#include <ostream>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "trackbed/core/binary_io.hpp"
#include "trackbed/granular/rigid_rotation.hpp"

namespace trackbed::granular {

void WallReaction::set_parts(int parts) {
  parts_.assign(static_cast<std::size_t>(std::max(parts, 1)), Part{});
}

void WallReaction::add(std::span<const BoundaryContact> contacts,
                       std::span<const Eigen::Vector3d> f) {
  for (std::size_t k = 0; k < contacts.size(); ++k) {
    force += f[k];
    moment += contacts[k].point.cross(f[k]);
  }
}

void WallReaction::add_part(int part, std::span<const BoundaryContact> contacts,
                            std::span<const Eigen::Vector3d> f) {
  Part& p = parts_[static_cast<std::size_t>(part)];
  p = Part{};
  for (std::size_t k = 0; k < contacts.size(); ++k) {
    p.force += f[k];
    p.moment += contacts[k].point.cross(f[k]);
  }
}

void WallReaction::finish() {
  for (const Part& p : parts_) {
    force += p.force;
    moment += p.moment;
  }
}

// ---------------------------------------------------------------- Wall

void Wall::find_contacts(const SphereView& spheres, double range,
                         std::vector<BoundaryContact>& out) {
  prepare_contacts(spheres, range, 1);
  find_contacts_in(spheres, range, 0, 0, static_cast<std::int32_t>(spheres.position.size()), out);
}

void Wall::apply_contact_forces(std::span<const BoundaryContact> contacts,
                                std::span<const Eigen::Vector3d> force) {
  reaction_.add(contacts, force);
}

void Wall::apply_contact_forces_in(int part, std::span<const BoundaryContact> contacts,
                                   std::span<const Eigen::Vector3d> force) {
  reaction_.add_part(part, contacts, force);
}

void Wall::finish_contact_forces() { reaction_.finish(); }

// ---------------------------------------------------------------- PlaneWall

PlaneWall::PlaneWall(std::string name, const Eigen::Vector3d& point, const Eigen::Vector3d& normal,
                     int material)
    : name_(std::move(name)), point0_(point), point_(point), material_(material) {
  const double len = normal.norm();
  if (!(len > 0.0) || !std::isfinite(len))
    throw std::invalid_argument(
        fmt::format("PlaneWall '{}': normal must be a non-zero finite vector", name_));
  normal_ = normal / len;
}

void PlaneWall::begin_step(double time, double /*dt*/) {
  point_ = point0_ + velocity_ * time;
  reaction_.clear();
}

void PlaneWall::prepare_contacts(const SphereView& spheres, double range, int parts) {
  reaction_.set_parts(parts);
  // A plane that did not move keeps, for the neighbour epoch, the spheres that can
  // reach it before the epoch ends; a moving one tests every sphere.
  const double reach = std::max(range, 0.0) + spheres.skin;
  refresh_candidates(spheres, velocity_.squaredNorm() == 0.0, [&](std::int32_t i) {
    return (spheres.position[i] - point_).dot(normal_) - spheres.radius[i] < reach;
  });
}

void PlaneWall::find_contacts_in(const SphereView& spheres, double range, int /*part*/,
                                 std::int32_t first, std::int32_t last,
                                 std::vector<BoundaryContact>& out) {
  const Eigen::Vector3d p = point_, nrm = normal_;
  auto test = [&](std::int32_t i) {
    const double dist = (spheres.position[i] - p).dot(nrm);
    const double gap = dist - spheres.radius[i];
    if (gap < range) {
      BoundaryContact c;
      c.sphere = i;
      c.feature = 0;
      c.point = spheres.position[i] - dist * nrm;
      c.normal = nrm;
      c.gap = gap;
      c.velocity = velocity_;
      out.push_back(c);
    }
  };
  for_each_candidate(first, last, test);
}

void PlaneWall::end_step(double /*time*/, double /*dt*/) {}

// ---------------------------------------------------------------- TriangleMesh

void TriangleMesh::add_box(const Eigen::Vector3d& lower, const Eigen::Vector3d& upper) {
  if (!(upper.array() > lower.array()).all())
    throw std::invalid_argument("TriangleMesh::add_box: upper must exceed lower on every axis");
  const auto base = static_cast<std::int32_t>(vertices.size());
  for (int k = 0; k < 8; ++k)
    vertices.emplace_back((k & 1) ? upper[0] : lower[0], (k & 2) ? upper[1] : lower[1],
                          (k & 4) ? upper[2] : lower[2]);
  // Vertex k = i + 2 j + 4 l; counter-clockwise seen from outside.
  static constexpr std::array<std::array<std::int32_t, 3>, 12> kTris{{{0, 2, 3},
                                                                      {0, 3, 1},
                                                                      {4, 5, 7},
                                                                      {4, 7, 6},
                                                                      {0, 1, 5},
                                                                      {0, 5, 4},
                                                                      {2, 6, 7},
                                                                      {2, 7, 3},
                                                                      {0, 4, 6},
                                                                      {0, 6, 2},
                                                                      {1, 3, 7},
                                                                      {1, 7, 5}}};
  for (const auto& t : kTris) triangles.push_back({base + t[0], base + t[1], base + t[2]});
}

void TriangleMesh::append(const TriangleMesh& other) {
  const auto base = static_cast<std::int32_t>(vertices.size());
  vertices.insert(vertices.end(), other.vertices.begin(), other.vertices.end());
  for (const auto& t : other.triangles)
    triangles.push_back({base + t[0], base + t[1], base + t[2]});
}

TriangleMesh read_stl(const std::string& path, double scale) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("read_stl: cannot open '{}'", path));
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  TriangleMesh mesh;
  std::map<std::array<double, 3>, std::int32_t> index;
  auto vertex = [&](double x, double y, double z) {
    const std::array<double, 3> key{x * scale, y * scale, z * scale};
    auto [it, inserted] = index.try_emplace(key, static_cast<std::int32_t>(mesh.vertices.size()));
    if (inserted) mesh.vertices.emplace_back(key[0], key[1], key[2]);
    return it->second;
  };
  bool binary = true;
  if (data.size() >= 84) {
    std::uint32_t count = 0;
    std::memcpy(&count, data.data() + 80, 4);
    binary = data.size() == 84 + 50 * static_cast<std::size_t>(count);
  }
  if (data.size() < 84 || !binary) {
    const auto head = data.substr(0, std::min<std::size_t>(data.size(), 512));
    if (head.rfind("solid", 0) != 0)
      throw std::runtime_error(
          fmt::format("read_stl: '{}' is neither binary STL (size {} != 84 + 50 n) nor ASCII STL "
                      "(no leading 'solid')",
                      path, data.size()));
    binary = false;
  }
  if (binary) {
    std::uint32_t count = 0;
    std::memcpy(&count, data.data() + 80, 4);
    for (std::uint32_t t = 0; t < count; ++t) {
      const char* rec = data.data() + 84 + 50 * static_cast<std::size_t>(t);
      float v[12];
      std::memcpy(v, rec, sizeof v);
      mesh.triangles.push_back(
          {vertex(v[3], v[4], v[5]), vertex(v[6], v[7], v[8]), vertex(v[9], v[10], v[11])});
    }
  } else {
    std::istringstream s(data);
    std::string word;
    std::vector<std::int32_t> corners;
    std::size_t line_vertices = 0;
    while (s >> word) {
      if (word == "vertex") {
        double x = 0, y = 0, z = 0;
        if (!(s >> x >> y >> z))
          throw std::runtime_error(fmt::format("read_stl: '{}': bad vertex line after {} vertices",
                                               path, line_vertices));
        ++line_vertices;
        corners.push_back(vertex(x, y, z));
      } else if (word == "endfacet") {
        if (corners.size() != 3)
          throw std::runtime_error(
              fmt::format("read_stl: '{}': facet {} has {} vertices, expected 3", path,
                          mesh.triangles.size(), corners.size()));
        mesh.triangles.push_back({corners[0], corners[1], corners[2]});
        corners.clear();
      }
    }
  }
  if (mesh.triangles.empty())
    throw std::runtime_error(fmt::format("read_stl: '{}' holds no triangles", path));
  return mesh;
}

// ---------------------------------------------------------------- RigidWall

namespace {

enum Region : int { kFace = 0, kEdge = 1, kVertex = 2 };

// Closest point on triangle (a, b, c) to p, by Voronoi regions (Ericson 2005, §5.1.5).
Eigen::Vector3d closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                    const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                    int& region) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) {
    region = kVertex;
    return a;
  }
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) {
    region = kVertex;
    return b;
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    region = kEdge;
    return a + (d1 / (d1 - d3)) * ab;
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) {
    region = kVertex;
    return c;
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    region = kEdge;
    return a + (d2 / (d2 - d6)) * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    region = kEdge;
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  }
  region = kFace;
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

}  // namespace

RigidWall::RigidWall(std::string name, TriangleMesh mesh, int material, const RigidPose& pose)
    : name_(std::move(name)), mesh_(std::move(mesh)), material_(material), pose_(pose) {
  if (mesh_.triangles.empty())
    throw std::invalid_argument(fmt::format("RigidWall '{}': the mesh has no triangles", name_));
  const auto nv = static_cast<std::int32_t>(mesh_.vertices.size());
  // Group coplanar triangles into facets (same unit normal and offset).
  std::vector<double> facet_offset;
  double size = 0.0;
  for (const auto& v : mesh_.vertices) size = std::max(size, v.cwiseAbs().maxCoeff());
  const double tol = 1e-9 * std::max(size, 1e-12);
  for (std::size_t t = 0; t < mesh_.triangles.size(); ++t) {
    const auto& tri = mesh_.triangles[t];
    for (auto k : tri)
      if (k < 0 || k >= nv)
        throw std::invalid_argument(
            fmt::format("RigidWall '{}': triangle {} refers to vertex {} of {}", name_, t, k, nv));
    const Eigen::Vector3d nrm = (mesh_.vertices[tri[1]] - mesh_.vertices[tri[0]])
                                    .cross(mesh_.vertices[tri[2]] - mesh_.vertices[tri[0]]);
    if (!(nrm.norm() > 0.0))
      throw std::invalid_argument(
          fmt::format("RigidWall '{}': triangle {} is degenerate (zero area)", name_, t));
    const Eigen::Vector3d u = nrm.normalized();
    const double off = u.dot(mesh_.vertices[tri[0]]);
    std::int32_t f = -1;
    for (std::size_t g = 0; g < facet_normal_.size(); ++g)
      if ((facet_normal_[g] - u).norm() < 1e-9 && std::abs(facet_offset[g] - off) < tol) {
        f = static_cast<std::int32_t>(g);
        break;
      }
    if (f < 0) {
      f = static_cast<std::int32_t>(facet_normal_.size());
      facet_normal_.push_back(u);
      facet_offset.push_back(off);
    }
    facet_of_triangle_.push_back(f);
  }
  update_world_geometry();
}

void RigidWall::set_prescribed_motion(std::function<RigidPose(double)> pose_of_time) {
  if (!pose_of_time)
    throw std::invalid_argument(fmt::format("RigidWall '{}': empty prescribed motion", name_));
  prescribed_ = std::move(pose_of_time);
  motion_ = Motion::Prescribed;
  pose_ = prescribed_(0.0);
  update_world_geometry();
}

void RigidWall::set_free(double mass, const Eigen::Vector3d& principal_moments,
                         const Eigen::Vector3d& gravity) {
  if (!(mass > 0.0) || !(principal_moments.minCoeff() > 0.0))
    throw std::invalid_argument(fmt::format(
        "RigidWall '{}': free motion needs mass > 0 (got {} kg) and principal moments > 0", name_,
        mass));
  mass_ = mass;
  inertia_ = principal_moments;
  gravity_ = gravity;
  motion_ = Motion::Free;
  angular_momentum_ =
      pose_.orientation *
      (inertia_.cwiseProduct(pose_.orientation.conjugate() * pose_.angular_velocity));
}

void RigidWall::set_load(std::function<Eigen::Vector3d(double)> force_of_time,
                         const Eigen::Vector3d& point_body) {
  load_ = std::move(force_of_time);
  load_point_ = point_body;
}

void SpringDashpotLoad::validate() const {
  if (!(std::abs(direction.norm() - 1.0) <= 1e-12))
    throw std::invalid_argument(
        fmt::format("spring-dashpot load: direction ({}, {}, {}) must be a unit vector (|d| = {})",
                    direction.x(), direction.y(), direction.z(), direction.norm()));
  if (!(stiffness >= 0.0) || !std::isfinite(stiffness))
    throw std::invalid_argument(fmt::format(
        "spring-dashpot load: stiffness k = {} N/m must be finite and >= 0", stiffness));
  if (!(damping >= 0.0) || !std::isfinite(damping))
    throw std::invalid_argument(
        fmt::format("spring-dashpot load: damping c = {} N s/m must be finite and >= 0", damping));
  if (!std::isfinite(anchor) || !std::isfinite(anchor_velocity) || !point_body.allFinite())
    throw std::invalid_argument(fmt::format(
        "spring-dashpot load: anchor a = {} m, its velocity {} m/s and the body point must be "
        "finite",
        anchor, anchor_velocity));
}

int RigidWall::add_spring_dashpot(const SpringDashpotLoad& load) {
  try {
    load.validate();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("RigidWall '{}': {}", name_, e.what()));
  }
  springs_.push_back(load);
  spring_force_.push_back(0.0);
  springs_evaluated_ = false;
  return static_cast<int>(springs_.size()) - 1;
}

void RigidWall::set_spring_dashpot_anchor(int index, double anchor, double anchor_velocity) {
  if (index < 0 || index >= spring_dashpot_count())
    throw std::invalid_argument(
        fmt::format("RigidWall '{}': spring-dashpot load {} does not exist ({} added)", name_,
                    index, spring_dashpot_count()));
  auto& s = springs_[static_cast<std::size_t>(index)];
  s.anchor = anchor;
  s.anchor_velocity = anchor_velocity;
}

void RigidWall::evaluate_springs(const Eigen::Vector3d& velocity,
                                 const Eigen::Vector3d& angular_velocity) {
  spring_resultant_.setZero();
  spring_moment_.setZero();
  const Eigen::Matrix3d rot = pose_.orientation.toRotationMatrix();
  for (std::size_t i = 0; i < springs_.size(); ++i) {
    const SpringDashpotLoad& s = springs_[i];
    const Eigen::Vector3d arm = rot * s.point_body;
    const Eigen::Vector3d x = pose_.position + arm;
    const Eigen::Vector3d v = velocity + angular_velocity.cross(arm);
    const double f = s.force(s.direction.dot(x), s.direction.dot(v));
    spring_force_[i] = f;
    spring_resultant_ += f * s.direction;
    spring_moment_ += arm.cross(f * s.direction);
  }
  springs_evaluated_ = true;
}

void RigidWall::set_constraints(const Eigen::Vector3d& translation_mask, bool lock_rotation) {
  mask_ = translation_mask;
  lock_rotation_ = lock_rotation;
  if (lock_rotation_) {
    pose_.angular_velocity.setZero();
    angular_momentum_.setZero();
  }
  pose_.velocity = pose_.velocity.cwiseProduct(mask_);
}

void RigidWall::update_world_geometry() {
  world_vertices_.resize(mesh_.vertices.size());
  const Eigen::Matrix3d rot = pose_.orientation.toRotationMatrix();
  box_lower_ = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  box_upper_ = -box_lower_;
  for (std::size_t k = 0; k < mesh_.vertices.size(); ++k) {
    world_vertices_[k] = pose_.position + rot * mesh_.vertices[k];
    box_lower_ = box_lower_.cwiseMin(world_vertices_[k]);
    box_upper_ = box_upper_.cwiseMax(world_vertices_[k]);
  }
  world_normals_.resize(mesh_.triangles.size());
  for (std::size_t t = 0; t < mesh_.triangles.size(); ++t)
    world_normals_[t] = rot * facet_normal_[static_cast<std::size_t>(facet_of_triangle_[t])];
}

void RigidWall::begin_step(double time, double dt) {
  if (motion_ == Motion::Prescribed) {
    pose_ = prescribed_(time);
  } else if (motion_ == Motion::Free) {
    // Velocity Verlet, first half: kick with the last step's force, then drift.
    Eigen::Vector3d f = mass_ * gravity_ + reaction_.force;
    Eigen::Vector3d torque = reaction_.moment - pose_.position.cross(reaction_.force);
    if (load_) {
      const Eigen::Vector3d fl = load_(time - dt);
      f += fl;
      torque += (pose_.orientation * load_point_).cross(fl);
    }
    if (!springs_.empty()) {
      // The force of the last end of step (the same in both half kicks around it);
      // before the first step, the force of the initial pose.
      if (!springs_evaluated_) evaluate_springs(pose_.velocity, pose_.angular_velocity);
      f += spring_resultant_;
      torque += spring_moment_;
      step_start_velocity_ = pose_.velocity;
      step_start_angular_velocity_ = pose_.angular_velocity;
    }
    pose_.velocity += (0.5 * dt / mass_) * f.cwiseProduct(mask_);
    pose_.position += dt * pose_.velocity;
    if (!lock_rotation_) {
      angular_momentum_ += 0.5 * dt * torque;
      pose_.angular_velocity = free_rotor_step(pose_.orientation, angular_momentum_, inertia_, dt);
    }
  }
  update_world_geometry();
  reaction_.clear();
}

bool RigidWall::near_box(const SphereView& spheres, std::int32_t i, double reach_extra) const {
  const Eigen::Vector3d& x = spheres.position[i];
  const double reach = spheres.radius[i] + reach_extra;
  return !(((x.array() + reach) < box_lower_.array()).any() ||
           ((x.array() - reach) > box_upper_.array()).any());
}

void RigidWall::prepare_contacts(const SphereView& spheres, double range, int parts) {
  reaction_.set_parts(parts);
  // A fixed body keeps, for the neighbour epoch, the spheres within range + skin
  // of its box; a moving one tests every sphere against its box at every step.
  refresh_candidates(spheres, motion_ == Motion::Fixed, [&](std::int32_t i) {
    return near_box(spheres, i, std::max(range, 0.0) + spheres.skin);
  });
}

void RigidWall::find_contacts_in(const SphereView& spheres, double range, int /*part*/,
                                 std::int32_t first, std::int32_t last,
                                 std::vector<BoundaryContact>& out) {
  struct Candidate {
    int region;
    double gap;
    std::int32_t tri;
    Eigen::Vector3d point, normal;
  };
  // Scratch of the calling thread (kept: no allocation per step once grown).
  thread_local std::vector<Candidate> cand;
  thread_local std::vector<std::int32_t> accepted_tris;
  const double reach0 = std::max(range, 0.0);
  auto sphere = [&](std::int32_t i) {
    const Eigen::Vector3d& x = spheres.position[i];
    const double r = spheres.radius[i];
    if (!near_box(spheres, i, reach0)) return;
    cand.clear();
    for (std::size_t t = 0; t < mesh_.triangles.size(); ++t) {
      const auto& tri = mesh_.triangles[t];
      const Eigen::Vector3d& nt = world_normals_[t];
      const double signed_dist = (x - world_vertices_[tri[0]]).dot(nt);
      if (signed_dist < 0.0 || signed_dist - r >= range) continue;  // behind, or too far
      int region = kFace;
      const Eigen::Vector3d p = closest_on_triangle(
          x, world_vertices_[tri[0]], world_vertices_[tri[1]], world_vertices_[tri[2]], region);
      const Eigen::Vector3d d = x - p;
      double dist;
      Eigen::Vector3d nrm;
      if (region == kFace) {
        dist = signed_dist;
        nrm = nt;
      } else {
        dist = d.norm();
        if (!(dist > 0.0)) continue;
        nrm = d / dist;
      }
      const double gap = dist - r;
      if (gap >= range) continue;
      cand.push_back({region, gap, static_cast<std::int32_t>(t), p, nrm});
    }
    if (cand.empty()) return;
    std::sort(cand.begin(), cand.end(), [](const Candidate& a, const Candidate& b) {
      if (a.region != b.region) return a.region < b.region;
      if (a.gap != b.gap) return a.gap < b.gap;
      return a.tri < b.tri;
    });
    accepted_tris.clear();
    const std::size_t first_out = out.size();
    for (const auto& c : cand) {
      const std::int32_t facet = facet_of_triangle_[static_cast<std::size_t>(c.tri)];
      bool drop = false;
      for (std::size_t k = first_out; k < out.size() && !drop; ++k) drop = out[k].feature == facet;
      // An edge or vertex point that lies on an accepted triangle is that contact again.
      for (std::size_t k = 0; k < accepted_tris.size() && !drop && c.region != kFace; ++k) {
        const auto& tri = mesh_.triangles[static_cast<std::size_t>(accepted_tris[k])];
        int reg = 0;
        const Eigen::Vector3d q =
            closest_on_triangle(c.point, world_vertices_[tri[0]], world_vertices_[tri[1]],
                                world_vertices_[tri[2]], reg);
        drop = (q - c.point).norm() <= 1e-9 * r;
      }
      if (drop) continue;
      accepted_tris.push_back(c.tri);
      BoundaryContact bc;
      bc.sphere = i;
      bc.feature = facet;
      bc.point = c.point;
      bc.normal = c.normal;
      bc.gap = c.gap;
      bc.velocity = pose_.velocity + pose_.angular_velocity.cross(c.point - pose_.position);
      out.push_back(bc);
    }
    // Keep the per-sphere contacts ordered by feature (the engine merges histories by key).
    std::sort(
        out.begin() + static_cast<std::ptrdiff_t>(first_out), out.end(),
        [](const BoundaryContact& a, const BoundaryContact& b) { return a.feature < b.feature; });
  };
  for_each_candidate(first, last, sphere);
}

void RigidWall::end_step(double time, double dt) {
  if (motion_ != Motion::Free) return;
  // Velocity Verlet, second half: kick with this step's force.
  Eigen::Vector3d f = mass_ * gravity_ + reaction_.force;
  Eigen::Vector3d torque = reaction_.moment - pose_.position.cross(reaction_.force);
  if (load_) {
    const Eigen::Vector3d fl = load_(time);
    f += fl;
    torque += (pose_.orientation * load_point_).cross(fl);
  }
  if (!springs_.empty()) {
    // The drifted pose, and the end-of-step velocity extrapolated from the half
    // step, v_{n+1/2} + (v_{n+1/2} - v_n) (spring_dashpot_load.hpp).
    evaluate_springs(2.0 * pose_.velocity - step_start_velocity_,
                     2.0 * pose_.angular_velocity - step_start_angular_velocity_);
    f += spring_resultant_;
    torque += spring_moment_;
  }
  pose_.velocity += (0.5 * dt / mass_) * f.cwiseProduct(mask_);
  if (!lock_rotation_) {
    angular_momentum_ += 0.5 * dt * torque;
    pose_.angular_velocity = angular_velocity(pose_.orientation, angular_momentum_, inertia_);
  }
}

void RigidWall::save_state(std::ostream& out) const {
  core::write_raw(out, pose_.position);
  core::write_raw(out, pose_.orientation.coeffs().eval());
  core::write_raw(out, pose_.velocity);
  core::write_raw(out, pose_.angular_velocity);
  core::write_raw(out, angular_momentum_);
  core::write_raw(out, reaction_.force);
  core::write_raw(out, reaction_.moment);
  // Only a body with spring-dashpot loads has more (the format of the others is
  // unchanged): the force kicked with last, and the anchors.
  if (springs_.empty()) return;
  core::write_raw(out, static_cast<std::uint8_t>(springs_evaluated_));
  core::write_raw(out, spring_resultant_);
  core::write_raw(out, spring_moment_);
  for (std::size_t i = 0; i < springs_.size(); ++i) {
    core::write_raw(out, spring_force_[i]);
    core::write_raw(out, springs_[i].anchor);
    core::write_raw(out, springs_[i].anchor_velocity);
  }
}

void RigidWall::load_state(std::istream& in) {
  Eigen::Vector4d q;
  core::read_raw(in, pose_.position);
  core::read_raw(in, q);
  pose_.orientation.coeffs() = q;
  core::read_raw(in, pose_.velocity);
  core::read_raw(in, pose_.angular_velocity);
  core::read_raw(in, angular_momentum_);
  core::read_raw(in, reaction_.force);
  core::read_raw(in, reaction_.moment);
  if (!springs_.empty()) {
    std::uint8_t evaluated = 0;
    core::read_raw(in, evaluated);
    springs_evaluated_ = evaluated != 0;
    core::read_raw(in, spring_resultant_);
    core::read_raw(in, spring_moment_);
    for (std::size_t i = 0; i < springs_.size(); ++i) {
      core::read_raw(in, spring_force_[i]);
      core::read_raw(in, springs_[i].anchor);
      core::read_raw(in, springs_[i].anchor_velocity);
    }
  }
  if (!in) throw std::runtime_error(fmt::format("RigidWall '{}': truncated state", name_));
  update_world_geometry();
}

}  // namespace trackbed::granular
