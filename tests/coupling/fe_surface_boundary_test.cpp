// FeSurfaceBoundary: broad/narrow phase, interpolated motion, nodal-force
// accumulation (DESIGN.md §5).
#include "trackbed/coupling/fe_surface_boundary.hpp"

#include <gtest/gtest.h>
#include <omp.h>
#include <Eigen/Geometry>

#include <cmath>
#include <random>
#include <stdexcept>

#include "plate_surface.hpp"
#include "trackbed/continuum/quad8.hpp"

namespace {

using trackbed::coupling::FeSurfaceBoundary;
using trackbed::coupling::FeSurfaceBoundaryOptions;
using trackbed::coupling::testing::PlateSurface;
using trackbed::granular::BoundaryContact;
using trackbed::granular::SphereView;

struct Spheres {
  std::vector<Eigen::Vector3d> x, v;
  std::vector<double> r;
  SphereView view() const { return {x, v, r}; }
  void add(const Eigen::Vector3d& p, double radius) {
    x.push_back(p);
    v.push_back(Eigen::Vector3d::Zero());
    r.push_back(radius);
  }
};

// 1,500 spheres over the 1.0 m x 0.36 m plate and 5 cm beyond its edges, radius
// in [r_lo, r_hi] [m], centre height(x, y) + r + [z_lo, z_hi] [m].
template <class Height>
Spheres spheres_over(const Height& height, std::mt19937& rng, double r_lo, double r_hi, double z_lo,
                     double z_hi) {
  std::uniform_real_distribution<double> ux(-0.05, 1.05), uy(-0.05, 0.41), uz(z_lo, z_hi),
      ur(r_lo, r_hi);
  Spheres sp;
  for (int k = 0; k < 1500; ++k) {
    const double x = ux(rng), y = uy(rng), r = ur(rng);
    sp.add({x, y, height(x, y) + r + uz(rng)}, r);
  }
  return sp;
}

// On a flat patch, a sphere anywhere (mid-face, over an edge, over a corner
// node) gets exactly one contact with the exact gap, point and normal.
TEST(FeSurfaceBoundary, FlatPatchOneExactContactAnywhere) {
  PlateSurface plate(4, 3, 0.0, 0.0, 0.25, 0.18);  // faces 0.0625 x 0.06 m
  FeSurfaceBoundary b(plate);
  const double r = 0.0175, overlap = 1e-4;
  Spheres sp;
  const double xs[] = {0.03, 0.0625, 0.125, 0.2, 0.001};
  const double ys[] = {0.02, 0.06, 0.12, 0.179};
  for (double x : xs)
    for (double y : ys) sp.add({x, y, r - overlap}, r);
  b.begin_step(0.0, 1e-6);
  std::vector<BoundaryContact> out;
  b.find_contacts(sp.view(), 0.0, out);
  ASSERT_EQ(out.size(), sp.x.size());
  for (std::size_t k = 0; k < out.size(); ++k) {
    EXPECT_EQ(out[k].sphere, static_cast<int>(k));
    EXPECT_NEAR(out[k].gap, -overlap, 1e-15);
    EXPECT_NEAR((out[k].normal - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-15);
    EXPECT_NEAR((out[k].point - Eigen::Vector3d(sp.x[k].x(), sp.x[k].y(), 0.0)).norm(), 0.0, 1e-15);
  }
  // Beyond the range: nothing; within a range: found with a positive gap.
  Spheres far;
  far.add({0.1, 0.1, r + 0.002}, r);
  out.clear();
  b.find_contacts(far.view(), 0.001, out);
  EXPECT_TRUE(out.empty());
  b.find_contacts(far.view(), 0.0025, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].gap, 0.002, 1e-15);
  // Off the patch (beyond its edge in plan, above it): the edge is the closest point.
  Spheres edge;
  edge.add({0.25 + 0.01, 0.09, 0.005}, r);
  out.clear();
  b.find_contacts(edge.view(), 0.0, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].gap, std::hypot(0.01, 0.005) - r, 1e-15);
  EXPECT_NEAR(out[0].normal.dot(Eigen::Vector3d(0.01, 0.0, 0.005).normalized()), 1.0, 1e-14);
}

// Renumbered spheres (a rank's engine rebuilt at a migration) keep their warm
// starts: each sphere's next closest-point solve starts on its own last face,
// not on the face of the sphere that had its number before; a new sphere
// starts cold. The contacts found afterwards are a fresh boundary's.
TEST(FeSurfaceBoundary, RenumberedSpheresKeepTheirWarmStarts) {
  PlateSurface plate(4, 3, 0.0, 0.0, 0.25, 0.18);  // faces 0.0625 x 0.06 m
  FeSurfaceBoundary b(plate);
  const double r = 0.0175, overlap = 1e-4;
  Spheres sp;
  sp.add({0.03, 0.02, r - overlap}, r);  // on a corner face
  sp.add({0.1, 0.1, r + 0.05}, r);       // far above: no contact
  sp.add({0.2, 0.15, r - overlap}, r);   // on the opposite corner face
  b.begin_step(0.0, 1e-6);
  std::vector<BoundaryContact> out;
  b.find_contacts(sp.view(), 0.0, out);
  ASSERT_EQ(out.size(), 2u);
  const int f0 = b.warm_face(0), f2 = b.warm_face(2);
  ASSERT_GE(f0, 0);
  ASSERT_GE(f2, 0);
  ASSERT_NE(f0, f2);
  EXPECT_EQ(b.warm_face(1), -1);
  // New numbering: old 2, a new sphere, old 0, old 1.
  const std::vector<std::int32_t> old_index{2, -1, 0, 1};
  b.renumber_spheres(old_index);
  EXPECT_EQ(b.warm_face(0), f2);
  EXPECT_EQ(b.warm_face(1), -1);
  EXPECT_EQ(b.warm_face(2), f0);
  EXPECT_EQ(b.warm_face(3), -1);
  Spheres re;
  re.add(sp.x[2], r);
  re.add({0.125, 0.09, r - overlap}, r);  // the new one, on a node
  re.add(sp.x[0], r);
  re.add(sp.x[1], r);
  out.clear();
  b.begin_step(1e-6, 1e-6);
  b.find_contacts(re.view(), 0.0, out);
  FeSurfaceBoundary fresh(plate);
  std::vector<BoundaryContact> ref;
  fresh.begin_step(1e-6, 1e-6);
  fresh.find_contacts(re.view(), 0.0, ref);
  ASSERT_EQ(out.size(), ref.size());
  ASSERT_EQ(out.size(), 3u);
  for (std::size_t k = 0; k < out.size(); ++k) {
    EXPECT_EQ(out[k].sphere, ref[k].sphere);
    EXPECT_NEAR(out[k].gap, ref[k].gap, 1e-15);
    EXPECT_NEAR((out[k].point - ref[k].point).norm(), 0.0, 1e-15);
  }
  EXPECT_EQ(b.warm_face(0), f2);
  EXPECT_EQ(b.warm_face(2), f0);
}

// A tilted patch (a plane through the origin with normal n): gap = n.c - r.
TEST(FeSurfaceBoundary, TiltedPlaneExactGapAndNormal) {
  const Eigen::Vector3d n = Eigen::Vector3d(-0.2, 0.1, 1.0).normalized();
  PlateSurface plate(5, 5, -0.15, -0.15, 0.3, 0.3,
                     [&](double x, double y) { return -(n.x() * x + n.y() * y) / n.z(); });
  FeSurfaceBoundary b(plate);
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  Spheres sp;
  std::vector<double> expect;
  for (int k = 0; k < 100; ++k) {
    Eigen::Vector3d c(u(rng), u(rng), 0.0);
    c.z() = -(n.x() * c.x() + n.y() * c.y()) / n.z();
    const double d = 0.016 + 0.002 * (k % 3);
    sp.add(c + d * n, 0.0175);
    expect.push_back(d - 0.0175);
  }
  b.begin_step(0.0, 1e-6);
  std::vector<BoundaryContact> out;
  b.find_contacts(sp.view(), 0.001, out);
  std::size_t within = 0;
  for (const double g : expect) within += (g <= 0.001) ? 1 : 0;
  ASSERT_EQ(out.size(), within);
  for (std::size_t k = 0; k < out.size(); ++k) {
    EXPECT_NEAR(out[k].gap, expect[out[k].sphere], 1e-14);
    EXPECT_NEAR(out[k].normal.dot(n), 1.0, 1e-14);
  }
}

// Brute force reference: every sphere against every face (no broad phase),
// the nearest contact per sphere. The grid must find the same, also after the
// surface moved beyond the margin (rebuild).
TEST(FeSurfaceBoundary, BroadPhaseMatchesBruteForceOnCurvedMovingSurface) {
  auto height = [](double x, double y) { return 0.02 * std::sin(6.0 * x) * std::cos(5.0 * y); };
  PlateSurface plate(16, 6, 0.0, 0.0, 1.0, 0.36, height);
  FeSurfaceBoundary b(plate);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> ux(-0.05, 1.05), uy(-0.05, 0.41), uz(-0.01, 0.03),
      ur(0.01, 0.025);
  Spheres sp;
  for (int k = 0; k < 1500; ++k) {
    const double x = ux(rng), y = uy(rng);
    sp.add({x, y, height(x, y) + ur(rng) + uz(rng)}, ur(rng));
  }
  const double range = 0.002;
  for (int round = 0; round < 2; ++round) {
    if (round == 1) {  // move the surface: 5 mm down and a bulge
      for (std::size_t i = 0; i < plate.u().size(); ++i) {
        const auto& p = plate.ref()[i];
        plate.u()[i] = Eigen::Vector3d(0.001 * p.y(), 0.0, -0.005 - 0.004 * std::sin(3.0 * p.x()));
      }
      b.read_fe_state(1e-3);
    }
    b.begin_step(round == 0 ? 0.0 : 1e-3, 1e-6);
    std::vector<BoundaryContact> out;
    b.find_contacts(sp.view(), range, out);
    // Brute force.
    std::vector<double> best(sp.x.size(), 1e300);
    const auto x = b.node_positions();
    for (const auto& f : plate.faces()) {
      trackbed::coupling::Quad8Nodes xn;
      for (int m = 0; m < 8; ++m) xn[m] = x[f.nodes[m]];
      for (std::size_t i = 0; i < sp.x.size(); ++i) {
        const auto cp = trackbed::coupling::quad8_closest_point(xn, sp.x[i]);
        const Eigen::Vector3d d = sp.x[i] - cp.point;
        const double sd = d.dot(cp.normal);
        if (!cp.inside && !(sd > 0.0)) continue;
        const double dist = cp.inside ? sd : d.norm();
        if (dist < -sp.r[i]) continue;
        best[i] = std::min(best[i], dist - sp.r[i]);
      }
    }
    std::vector<double> found(sp.x.size(), 1e300);
    for (const auto& c : out) found[c.sphere] = std::min(found[c.sphere], c.gap);
    int expected_count = 0;
    for (std::size_t i = 0; i < sp.x.size(); ++i) {
      if (best[i] <= range) {
        ++expected_count;
        EXPECT_NEAR(found[i], best[i], 1e-13) << "sphere " << i << " round " << round;
      } else {
        EXPECT_EQ(found[i], 1e300) << "sphere " << i << " round " << round;
      }
    }
    EXPECT_GT(expected_count, 150);
    EXPECT_EQ(b.stats().rebuilds, round + 1);
  }
}

// Motion between FE states is linear in time; the surface velocity is its derivative.
// The narrow phase on 1 and on 2 threads (1,500 spheres: above the parallel
// threshold), with a neighbour epoch (the per-sphere face lists of the epoch)
// over 30 steps in which the spheres drift by up to 0.8 mm (within skin / 2),
// and without one (the faces of the sphere's grid cell): bit-identical
// contacts, and the same forces give bit-identical nodal forces and impulses.
// Mode 0 and 1: find_contacts on 1 and 2 threads (its own parallel region); mode 2:
// the engine's path, prepare_contacts then find_contacts_in / apply_contact_forces_in
// for 3 sphere ranges on 2 threads at once, then finish_contact_forces.
TEST(FeSurfaceBoundary, ContactsAndNodalForcesIndependentOfThreadCount) {
  auto height = [](double x, double y) { return 0.02 * std::sin(6.0 * x) * std::cos(5.0 * y); };
  constexpr int kModes = 3, kParts = 3;
  std::vector<std::vector<BoundaryContact>> contacts[2][kModes];
  std::vector<Eigen::Vector3d> nodal[2][kModes];
  const int saved = omp_get_max_threads();
  for (int epoch = 0; epoch < 2; ++epoch) {
    for (int mode = 0; mode < kModes; ++mode) {
      omp_set_num_threads(mode == 0 ? 1 : 2);
      PlateSurface plate(16, 6, 0.0, 0.0, 1.0, 0.36, height);
      FeSurfaceBoundary b(plate);
      std::mt19937 rng(21);
      Spheres sp = spheres_over(height, rng, 0.01, 0.025, -0.01, 0.01);
      std::uniform_real_distribution<double> uv(-1.0, 1.0);
      std::vector<Eigen::Vector3d> drift(sp.x.size());
      for (auto& d : drift) d = Eigen::Vector3d(uv(rng), uv(rng), uv(rng)) * 1.5e-5;
      auto force_of = [](const BoundaryContact& c) {
        return Eigen::Vector3d(-(100.0 + c.gap * 1e4) * c.normal + Eigen::Vector3d(0.3, -0.2, 0.0));
      };
      const auto n = static_cast<std::int32_t>(sp.x.size());
      for (int step = 0; step < 30; ++step) {
        for (std::size_t i = 0; i < sp.x.size(); ++i) sp.x[i] += drift[i];
        b.begin_step(1e-6 * (step + 1), 1e-6);
        SphereView view = sp.view();
        if (epoch == 1) {
          view.epoch = 7;
          view.skin = 0.002;
        }
        std::vector<BoundaryContact> out;
        if (mode < 2) {
          b.find_contacts(view, 0.0005, out);
          std::vector<Eigen::Vector3d> f(out.size());
          for (std::size_t k = 0; k < out.size(); ++k) f[k] = force_of(out[k]);
          b.apply_contact_forces(out, f);
        } else {
          ASSERT_TRUE(b.finds_contacts_by_range());
          b.prepare_contacts(view, 0.0005, kParts);
          std::vector<BoundaryContact> part_out[kParts];
          std::vector<Eigen::Vector3d> part_f[kParts];
#pragma omp parallel for schedule(static, 1) num_threads(2)
          for (int p = 0; p < kParts; ++p) {
            b.find_contacts_in(view, 0.0005, p, n * p / kParts, n * (p + 1) / kParts, part_out[p]);
            for (const auto& c : part_out[p]) part_f[p].push_back(force_of(c));
            b.apply_contact_forces_in(p, part_out[p], part_f[p]);
          }
          b.finish_contact_forces();
          for (const auto& po : part_out) out.insert(out.end(), po.begin(), po.end());
        }
        b.end_step(1e-6 * (step + 1), 1e-6);
        contacts[epoch][mode].push_back(std::move(out));
      }
      EXPECT_GT(contacts[epoch][mode].back().size(), 200u);
      EXPECT_GE(b.candidate_spheres(), 256u);  // the parallel narrow phase runs
      nodal[epoch][mode] = b.averaged_nodal_forces();
      const auto step_nodal = b.force();
      nodal[epoch][mode].push_back(step_nodal);
    }
    for (int mode = 1; mode < kModes; ++mode) {
      const auto& c1 = contacts[epoch][0];
      const auto& c2 = contacts[epoch][mode];
      ASSERT_EQ(c1.size(), c2.size());
      for (std::size_t st = 0; st < c1.size(); ++st) {
        ASSERT_EQ(c1[st].size(), c2[st].size()) << "step " << st << " mode " << mode;
        for (std::size_t k = 0; k < c1[st].size(); ++k) {
          const auto& a = c1[st][k];
          const auto& c = c2[st][k];
          EXPECT_TRUE(a.sphere == c.sphere && a.feature == c.feature && a.gap == c.gap &&
                      a.point == c.point && a.normal == c.normal && a.velocity == c.velocity)
              << "step " << st << " contact " << k << " epoch " << epoch << " mode " << mode;
        }
      }
      ASSERT_EQ(nodal[epoch][0].size(), nodal[epoch][mode].size());
      // find_contacts on any thread count sums the same contacts in the same order:
      // bit-identical. By parts, each part is summed first: equal to rounding.
      double scale = 0.0;
      for (const auto& v : nodal[epoch][0]) scale = std::max(scale, v.norm());
      for (std::size_t i = 0; i < nodal[epoch][0].size(); ++i) {
        if (mode == 1)
          EXPECT_TRUE(nodal[epoch][0][i] == nodal[epoch][1][i]) << "node " << i;
        else
          EXPECT_LE((nodal[epoch][0][i] - nodal[epoch][mode][i]).norm(), 1e-13 * scale)
              << "node " << i;
      }
    }
  }
  // With and without the epoch lists: the same contacts (the lists are exact).
  for (std::size_t st = 0; st < contacts[0][0].size(); ++st) {
    ASSERT_EQ(contacts[0][0][st].size(), contacts[1][0][st].size());
    for (std::size_t k = 0; k < contacts[0][0][st].size(); ++k)
      EXPECT_TRUE(contacts[0][0][st][k].point == contacts[1][0][st][k].point &&
                  contacts[0][0][st][k].gap == contacts[1][0][st][k].gap);
  }
  omp_set_num_threads(saved);
}

TEST(FeSurfaceBoundary, InterpolatesFaceMotionBetweenFeStates) {
  PlateSurface plate(2, 2, 0.0, 0.0, 0.2, 0.2);
  FeSurfaceBoundaryOptions opt;
  opt.motion = trackbed::coupling::FaceMotion::Interpolated;
  FeSurfaceBoundary b(plate, opt);
  for (auto& u : plate.u()) u = Eigen::Vector3d(0.0, 0.0, -0.004);
  for (auto& v : plate.v()) v = Eigen::Vector3d(0.0, 0.0, -9.0);  // not what the DEM sees
  const double t1 = 2e-4;
  b.read_fe_state(t1);
  Spheres sp;
  sp.add({0.07, 0.11, 0.0175}, 0.0175);
  for (const double theta : {0.25, 0.5, 1.0}) {
    b.begin_step(theta * t1, 5e-6);
    std::vector<BoundaryContact> out;
    b.find_contacts(sp.view(), 0.01, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_NEAR(out[0].gap, 0.004 * theta, 1e-15);
    EXPECT_NEAR((out[0].velocity - Eigen::Vector3d(0, 0, -0.004 / t1)).norm(), 0.0, 1e-12);
  }
  // Beyond the last FE state the state is held with the FE's velocities.
  b.begin_step(2.0 * t1, 5e-6);
  std::vector<BoundaryContact> out;
  b.find_contacts(sp.view(), 0.01, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].gap, 0.004, 1e-15);
  EXPECT_NEAR(out[0].velocity.z(), -9.0, 1e-12);
  // Before the previous state: refused.
  EXPECT_THROW(b.begin_step(-1e-4, 5e-6), std::invalid_argument);
  EXPECT_THROW(b.read_fe_state(t1), std::invalid_argument);
}

// Default motion: held at the latest FE state, at rest, until the next one
// is read; the DEM-side work is the last step's nodal forces over the jump.
TEST(FeSurfaceBoundary, HoldsFacesAtLatestFeState) {
  PlateSurface plate(2, 2, 0.0, 0.0, 0.2, 0.2);
  FeSurfaceBoundary b(plate);
  Spheres sp;
  sp.add({0.07, 0.11, 0.0175 - 1e-5}, 0.0175);
  for (auto& v : plate.v()) v = Eigen::Vector3d(0.0, 0.0, -2.0);  // ignored: held
  double work_ref = 0.0;
  for (int k = 1; k <= 3; ++k) {
    b.begin_step(k * 1e-6, 1e-6);
    std::vector<BoundaryContact> out;
    b.find_contacts(sp.view(), 0.0, out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_NEAR(out[0].gap, -1e-5, 1e-15);
    EXPECT_EQ(out[0].velocity.norm(), 0.0);
    const std::vector<Eigen::Vector3d> f = {Eigen::Vector3d(0.0, 0.0, -3.0 * k)};
    b.apply_contact_forces(out, f);
    b.end_step(k * 1e-6, 1e-6);
  }
  EXPECT_EQ(b.total_dem_work(), 0.0);
  for (auto& u : plate.u()) u = Eigen::Vector3d(0.0, 0.0, -2e-6);
  b.read_fe_state(3e-6);
  work_ref = -9.0 * -2e-6;  // last step's force (sum of its nodal parts) times the jump
  EXPECT_NEAR(b.total_dem_work(), work_ref, 1e-12 * work_ref);
  b.begin_step(4e-6, 1e-6);
  std::vector<BoundaryContact> out;
  b.find_contacts(sp.view(), 0.0, out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].gap, -1e-5 + 2e-6, 1e-15);
}

// Predicted motion: forward from the latest FE state with its
// velocity and the finite-difference acceleration of the last two states.
TEST(FeSurfaceBoundary, PredictsFaceMotionFromLatestFeState) {
  PlateSurface plate(2, 2, 0.0, 0.0, 0.2, 0.2);
  FeSurfaceBoundaryOptions opt;
  opt.motion = trackbed::coupling::FaceMotion::Predicted;
  FeSurfaceBoundary b(plate, opt);
  Spheres sp;
  sp.add({0.07, 0.11, 0.0175}, 0.0175);
  auto gap_at = [&](double t) {
    b.begin_step(t, 5e-6);
    std::vector<BoundaryContact> out;
    b.find_contacts(sp.view(), 0.05, out);
    EXPECT_EQ(out.size(), 1u);
    return std::make_pair(out[0].gap, out[0].velocity.z());
  };
  // State 1 at t = 0 (at rest) was read at construction; state 2 at t1.
  for (auto& u : plate.u()) u = Eigen::Vector3d(0.0, 0.0, -0.001);
  for (auto& v : plate.v()) v = Eigen::Vector3d(0.0, 0.0, -2.0);
  const double t1 = 1e-3;
  b.read_fe_state(t1);
  const double a = -2.0 / t1;  // (v(t1) - v(0)) / t1
  for (const double tau : {0.0, 2e-4, 1e-3}) {
    const auto [gap, vz] = gap_at(t1 + tau);
    EXPECT_NEAR(gap, 0.001 + 2.0 * tau - 0.5 * a * tau * tau, 1e-15);
    EXPECT_NEAR(vz, -2.0 + a * tau, 1e-12);
  }
  EXPECT_THROW(b.begin_step(0.5 * t1, 5e-6), std::invalid_argument);
}

// Forces -> impulse-averaged nodal forces: the sum equals the time-averaged
// contact force, the moment that of the forces at their points, and each
// node gets N_i(s, t) of each force.
TEST(FeSurfaceBoundary, HandsOffImpulseAveragedNodalForces) {
  PlateSurface plate(3, 3, 0.0, 0.0, 0.3, 0.3,
                     [](double x, double y) { return 0.01 * x * x - 0.02 * x * y; });
  FeSurfaceBoundaryOptions opt;
  opt.fe_load = trackbed::coupling::FeLoadSampling::HeldConstant;
  FeSurfaceBoundary b(plate, opt);
  Spheres sp;
  sp.add({0.041, 0.163, 0.017}, 0.0175);
  sp.add({0.2, 0.2, 0.015}, 0.0175);
  sp.add({0.1, 0.05, 0.017}, 0.0175);
  const double dts[] = {1e-6, 2e-6, 0.5e-6, 1.5e-6};
  Eigen::Vector3d impulse = Eigen::Vector3d::Zero(), moment_impulse = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> nodal(plate.node_count(), Eigen::Vector3d::Zero());
  double time = 0.0, window = 0.0;
  for (int k = 0; k < 4; ++k) {
    b.begin_step(time + dts[k], dts[k]);
    std::vector<BoundaryContact> out;
    b.find_contacts(sp.view(), 0.0, out);
    ASSERT_EQ(out.size(), 3u);
    std::vector<Eigen::Vector3d> f;
    for (std::size_t c = 0; c < out.size(); ++c) {
      f.emplace_back(10.0 * (k + 1), -5.0 * c, -100.0 - 20.0 * k * c);
    }
    b.apply_contact_forces(out, f);
    b.end_step(time + dts[k], dts[k]);
    Eigen::Vector3d step_f = Eigen::Vector3d::Zero();
    for (std::size_t c = 0; c < out.size(); ++c) {
      impulse += dts[k] * f[c];
      moment_impulse += dts[k] * out[c].point.cross(f[c]);
      step_f += f[c];
      // Reference nodal split: (s, t) of the contact point by the in-plane inverse map.
      const auto& faces = plate.faces();
      for (const auto& face : faces) {
        trackbed::coupling::Quad8Nodes xn;
        for (int m = 0; m < 8; ++m) xn[m] = b.node_positions()[face.nodes[m]];
        const auto inv =
            trackbed::coupling::quad8_inverse_xy(xn, out[c].point.x(), out[c].point.y());
        if (!inv.inside) continue;
        const auto n = trackbed::continuum::quad8::shape(inv.s, inv.t);
        for (int m = 0; m < 8; ++m) nodal[face.nodes[m]] += dts[k] * n[m] * f[c];
        break;
      }
    }
    EXPECT_LE((b.force() - step_f).norm(), 1e-12 * step_f.norm());
    time += dts[k];
    window += dts[k];
  }
  const auto tr = b.hand_off_nodal_forces();
  EXPECT_EQ(plate.hand_offs(), 1);
  EXPECT_NEAR(tr.window, window, 1e-20);
  const Eigen::Vector3d favg = impulse / window;
  EXPECT_LE((tr.force - favg).norm(), 1e-12 * favg.norm());
  EXPECT_LE((tr.moment - moment_impulse / window).norm(), 1e-12 * favg.norm());
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), mom = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < plate.node_count(); ++i) {
    EXPECT_LE((plate.forces()[i] - nodal[i] / window).norm(), 1e-10 * favg.norm()) << i;
    sum += plate.forces()[i];
    mom += b.node_positions()[i].cross(plate.forces()[i]);
  }
  EXPECT_LE((sum - favg).norm(), 1e-12 * favg.norm());
  // The surface did not move: nodal moment == contact moment.
  EXPECT_LE((mom - tr.moment).norm(), 1e-12 * favg.norm());
  // A fresh window starts empty.
  const auto tr2 = b.hand_off_nodal_forces();
  EXPECT_EQ(tr2.window, 0.0);
  EXPECT_EQ(tr2.force.norm(), 0.0);
}

// For a trapezoidal FE integrator the passed loads make each step's impulse
// dt (f_n + f_{n+1}) / 2 equal to the window's average.
TEST(FeSurfaceBoundary, TrapezoidalHandOffMatchesStepImpulse) {
  PlateSurface plate(1, 1, 0.0, 0.0, 0.1, 0.1);
  FeSurfaceBoundary b(plate);  // FeLoadSampling::Trapezoidal by default
  Spheres sp;
  sp.add({0.03, 0.06, 0.017}, 0.0175);
  std::vector<Eigen::Vector3d> previous(plate.node_count(), Eigen::Vector3d::Zero());
  for (int window = 0; window < 4; ++window) {
    const double fz = -10.0 * (window + 1) * (window % 2 ? 1.0 : 3.0);
    for (int k = 0; k < 5; ++k) {
      b.begin_step(1e-6 * (5 * window + k + 1), 1e-6);
      std::vector<BoundaryContact> out;
      b.find_contacts(sp.view(), 0.0, out);
      ASSERT_EQ(out.size(), 1u);
      const std::vector<Eigen::Vector3d> f = {Eigen::Vector3d(0.0, 1.0, fz)};
      b.apply_contact_forces(out, f);
      b.end_step(0.0, 1e-6);
    }
    const auto tr = b.hand_off_nodal_forces();
    EXPECT_NEAR(tr.force.z(), fz, 1e-12 * std::abs(fz));
    const auto avg = b.applied_nodal_forces();
    for (std::size_t i = 0; i < plate.node_count(); ++i) {
      EXPECT_LE((0.5 * (previous[i] + plate.forces()[i]) - avg[i]).norm(), 1e-12 * std::abs(fz));
    }
    previous = plate.forces();
  }
}

TEST(FeSurfaceBoundary, RejectsMismatchedContacts) {
  PlateSurface plate(2, 2, 0.0, 0.0, 0.2, 0.2);
  FeSurfaceBoundary b(plate);
  Spheres sp;
  sp.add({0.05, 0.05, 0.017}, 0.0175);
  b.begin_step(0.0, 1e-6);
  std::vector<BoundaryContact> out;
  b.find_contacts(sp.view(), 0.0, out);
  ASSERT_EQ(out.size(), 1u);
  const std::vector<Eigen::Vector3d> two(2, Eigen::Vector3d::Zero());
  std::vector<BoundaryContact> doubled = {out[0], out[0]};
  EXPECT_THROW(b.apply_contact_forces(doubled, two), std::invalid_argument);
}

}  // namespace
