// Packed ballast layer: a small periodic box settles under gravity (issue 5 tests).
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "trackbed/granular/ballast_pack.hpp"
#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;

TEST(Packing, SolidVolumeOfKnownSpheres) {
  // Two disjoint spheres fully inside, one half inside the box top.
  const std::vector<Eigen::Vector3d> c{{0.1, 0.1, 0.1}, {0.3, 0.1, 0.1}, {0.2, 0.3, 0.4}};
  const std::vector<double> r{0.05, 0.05, 0.05};
  const double v1 = 4.0 / 3.0 * std::numbers::pi * 0.05 * 0.05 * 0.05;
  const double v = solid_volume_in_box(c, r, {0, 0, 0}, {0.4, 0.4, 0.4}, 0.002);
  EXPECT_NEAR(v / (2.5 * v1), 1.0, 0.005);
  // Periodic images: a sphere across the x side counts whole.
  const std::vector<Eigen::Vector3d> c2{{0.01, 0.2, 0.2}};
  const double vp = solid_volume_in_box(c2, r, {0, 0, 0}, {0.4, 0.4, 0.4}, 0.002, true, false);
  EXPECT_NEAR(vp / v1, 1.0, 0.005);
  const double vn = solid_volume_in_box(c2, r, {0, 0, 0}, {0.4, 0.4, 0.4}, 0.002, false, false);
  EXPECT_LT(vn / v1, 0.7);
  // The reference slice volume: (2.0 + 1.5) / 2 * 0.3 * 0.23 m^3.
  EXPECT_NEAR(PackRegion::reference_slice().volume(), 0.12075, 1e-12);
  EXPECT_TRUE(PackRegion::reference_slice().contains_xz(1.0, 0.29));
  EXPECT_FALSE(PackRegion::reference_slice().contains_xz(0.1, 0.29));
}

// Trimming to the reference trapezoid (bottom 2.0 m, top 1.5 m centred, height
// 0.3 m): a grid of clump centres is kept exactly where the closed form
// z0 <= z <= z0 + 0.3 and |x - 1| <= 1 - 0.25 z / 0.3 holds, in input order.
TEST(Packing, TrimToTrapezoidKeepsExactlyTheCentresInsideTheProfile) {
  const PackRegion region = PackRegion::reference_slice();
  std::vector<PackedClump> grid;
  for (int i = 0; i < 221; ++i)
    for (int k = 0; k < 41; ++k) {
      PackedClump c;
      c.template_id = i * 41 + k;
      // Offsets of 0.37 of a step keep every point off the profile's edges.
      c.position =
          Eigen::Vector3d(-0.1 + 0.01 * (i + 0.37), 0.05 + 0.001 * k, -0.05 + 0.01 * (k + 0.37));
      c.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * k, Eigen::Vector3d::UnitX()));
      grid.push_back(c);
    }
  const auto inside = [](const Eigen::Vector3d& x) {
    return x.z() >= 0.0 && x.z() <= 0.3 && std::abs(x.x() - 1.0) <= 1.0 - 0.25 * x.z() / 0.3;
  };
  const std::vector<PackedClump> kept = trim_to_profile(grid, region);
  std::size_t expected = 0;
  for (const auto& c : grid) expected += inside(c.position) ? 1 : 0;
  ASSERT_EQ(kept.size(), expected);
  // The trapezoid's area over the grid's cell area, to one cell per edge crossing.
  EXPECT_NEAR(static_cast<double>(expected), 0.525 / (0.01 * 0.01), 2.0 * (2.0 + 1.5 + 0.8) / 0.01);
  int last = -1;
  for (const auto& c : kept) {
    EXPECT_TRUE(inside(c.position));
    EXPECT_GT(c.template_id, last);  // input order kept
    last = c.template_id;
    const auto& g = grid[static_cast<std::size_t>(c.template_id)];
    EXPECT_EQ(c.position, g.position);
    EXPECT_EQ(c.orientation.coeffs(), g.orientation.coeffs());
  }
}

// A small trapezoid pile (bottom 0.25 m, top 0.15 m, height 0.05 m, periodic
// y): poured in the walled box, trimmed to the profile, settled again without
// x-walls. At rest the floor alone carries the pile: vertical reaction = weight
// and no net horizontal force (nothing else can balance one), within 0.5 %.
TEST(Packing, SlowTrapezoidPileTrimmedSettlesOnTheFloor) {
  const TemplateLibrary lib = generate_template_library(
      10, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, ClumpGenerationParams{}, 7);
  PackRegion region = PackRegion::trapezoid(0.0, 0.0, 0.25, 0.15, 0.05, 0.0, 0.13);
  BallastPackParams p;
  p.stone.youngs_modulus = 2e7;
  p.stone.friction = 0.6;
  p.boundary_material = p.stone;
  p.rest.kinetic_energy_fraction = 1e-7;
  p.seed = 5;
  std::vector<PackProgress> seen;
  p.progress = [&](const PackProgress& pr) { seen.push_back(pr); };
  auto floor =
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 1);
  const BallastPack pack = pack_ballast(lib, SieveGradation::en13450_31_5_50(), region, floor, p);
  const auto& r = pack.report;
  EXPECT_TRUE(r.settled);
  // The progress reports (issue 18: the pour shows its progress): the pour,
  // then the settle after the trim; simulated time and steps only grow, the
  // bound on the end never grows and is never passed, and the last report is
  // the end of the pack, at rest.
  ASSERT_GT(seen.size(), 2u);
  EXPECT_EQ(seen.front().phase, "pour");
  EXPECT_EQ(seen.front().rest, "not tested while the stones fall");
  EXPECT_EQ(seen.back().phase, "final settle");
  for (const auto& pr : seen) EXPECT_EQ(pr.phase_count, 2);
  for (std::size_t i = 1; i < seen.size(); ++i) {
    EXPECT_GE(seen[i].time, seen[i - 1].time);
    EXPECT_GT(seen[i].steps, seen[i - 1].steps);
    EXPECT_LE(seen[i].time_bound, seen[i - 1].time_bound);
    EXPECT_LE(seen[i].time, seen[i].time_bound);
    EXPECT_GE(seen[i].phase_index, seen[i - 1].phase_index);
  }
  EXPECT_DOUBLE_EQ(seen.back().time, r.simulated_time);
  EXPECT_EQ(seen.back().steps, r.steps);
  EXPECT_EQ(seen.back().rest, "");
  EXPECT_LT(r.clumps, r.poured_clumps);  // the shoulders were cut away
  EXPECT_GT(r.clumps, 10);
  EXPECT_NEAR(-r.floor_reaction.z() / r.weight, 1.0, 0.005);
  EXPECT_LT(std::abs(r.floor_reaction.x()) + std::abs(r.floor_reaction.y()), 0.005 * r.weight);
  double mass = 0.0;
  for (const auto& c : pack.clumps) {
    mass += pack.templates[static_cast<std::size_t>(c.template_id)].mass;
    EXPECT_GT(c.position.z(), 0.0);
    EXPECT_LT(c.position.z(), 0.05);  // nothing climbs above the trimmed top
  }
  EXPECT_NEAR(mass, r.mass, 1e-9 * r.mass);
  EXPECT_LT(r.max_overlap_ratio, 0.05);
}

// A periodic 0.13 m x 0.13 m box filled to 0.12 m (a periodic side must hold
// three neighbour cells of 2 r_max + skin, ~0.042 m for these stones): settles to rest on a plane
// floor, which then carries exactly the weight (no side walls to take any).
// The stone is softened (E = 2e7 Pa) to allow a 16x larger time step; the
// statics tested here do not depend on E. "Slow": skipped under sanitizers.
TEST(Packing, SlowSmallBoxSettlesFloorCarriesWeight) {
  ClumpGenerationParams gp;
  const TemplateLibrary lib =
      generate_template_library(12, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, gp, 3);
  PackRegion region = PackRegion::box({0, 0, 0}, {0.13, 0.13, 0.12});
  region.periodic_x = true;
  region.periodic_y = true;
  BallastPackParams p;
  p.stone.youngs_modulus = 2e7;
  p.stone.friction = 0.6;
  p.boundary_material = p.stone;
  p.trim = false;
  p.overfill = 1.0;
  p.seed = 9;
  // Stricter than the default 1e-6, so that the residual elastic vibration
  // (M a) is well below the 0.5 % asserted on the floor reaction.
  p.rest.kinetic_energy_fraction = 1e-7;
  auto floor =
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 1);
  const BallastPack pack = pack_ballast(lib, SieveGradation::en13450_31_5_50(), region, floor, p);
  const auto& r = pack.report;
  EXPECT_TRUE(r.settled);
  EXPECT_GT(r.clumps, 25);
  // The force on the floor (from the stones) points down and equals the weight.
  EXPECT_NEAR(-r.floor_reaction.z() / r.weight, 1.0, 0.005);
  EXPECT_LT(std::abs(r.floor_reaction.x()) + std::abs(r.floor_reaction.y()), 0.005 * r.weight);
  EXPECT_GT(r.porosity, 0.35);
  EXPECT_LT(r.porosity, 0.50);
  EXPECT_LT(r.max_overlap_ratio, 0.05);
  EXPECT_GT(r.coordination_number, 3.0);
  for (const auto& c : pack.clumps) EXPECT_GT(c.position.z(), 0.0);
}

// Vibration compaction (container-frame pseudo-force): afterwards the bed is
// at rest again, the pseudo-force is gone (floor carries exactly the weight)
// and the bed is not looser than before.
TEST(Packing, SlowVibrationCompactionEndsAtRest) {
  const TemplateLibrary lib = generate_template_library(
      8, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, ClumpGenerationParams{}, 4);
  PackRegion region = PackRegion::box({0, 0, 0}, {0.13, 0.13, 0.08});
  region.periodic_x = true;
  BallastPackParams p;
  p.stone.youngs_modulus = 2e7;
  p.boundary_material = p.stone;
  p.trim = false;
  p.overfill = 1.0;
  p.vibration_time = 0.15;
  p.vibration_frequency = 35.0;
  p.vibration_acceleration = 0.8;
  p.rest.kinetic_energy_fraction = 1e-7;
  auto floor =
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 1);
  const BallastPack pack = pack_ballast(lib, SieveGradation::en13450_31_5_50(), region, floor, p);
  const auto& r = pack.report;
  EXPECT_TRUE(r.settled);
  EXPECT_NEAR(-r.floor_reaction.z() / r.weight, 1.0, 0.005);
  EXPECT_GT(r.porosity, 0.35);
  EXPECT_LT(r.porosity, 0.50);
  EXPECT_LT(r.porosity, r.porosity_before_vibration + 0.01);
}

// The held shoulders of the reference trapezoid (bottom 2.0 m, top 1.5 m,
// height 0.3 m): two walls through the sloping edges, normals inwards; the
// centre line's distance to each at height z is the half-width there,
// 1 - 0.25 z / 0.3, times the slope's cosine 0.3 / sqrt(0.3^2 + 0.25^2).
TEST(Packing, SideWallsOfTheTrapezoidAreItsSlopesFacingInwards) {
  const PackRegion region = PackRegion::reference_slice();
  const auto walls = side_walls(region, 1);
  ASSERT_EQ(walls.size(), 2u);
  const double cosine = 0.3 / std::hypot(0.3, 0.25);
  for (const double z : {0.0, 0.1, 0.29}) {
    const Eigen::Vector3d p(1.0, 0.1, z);
    for (const auto& w : walls) {
      EXPECT_NEAR((p - w->point()).dot(w->normal()), (1.0 - 0.25 * z / 0.3) * cosine, 1e-12);
      EXPECT_NEAR(w->normal().y(), 0.0, 0.0);
      EXPECT_LT(w->normal().z(), 0.0);  // the slopes overhang the bed
      EXPECT_EQ(w->material(), 1);
    }
  }
  // A box has vertical sides: its x-walls.
  const auto box = side_walls(PackRegion::box({0, 0, 0}, {1, 1, 1}), 0);
  ASSERT_EQ(box.size(), 2u);
  EXPECT_NEAR(std::abs(box[0]->normal().x()), 1.0, 1e-15);
}

// The track model's bed preparation at the defaults users get (issue 23):
// real stone stiffness (E = 5 GPa), the default rest test, a low-friction
// pour, held shoulders. A small trapezoid (bottom 0.3 m, top 0.2 m, 0.08 m
// high, walled y-sides 0.13 m apart). At the end the bed is at rest by every
// measure, the floor and the two shoulder walls carry exactly its weight
// (0.5 %), nothing pokes through a wall, and no clump lies above the top.
TEST(Packing, SlowHeldTrapezoidAtDefaultsEndsAtRestAgainstItsWalls) {
  const TemplateLibrary lib = generate_template_library(
      8, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, ClumpGenerationParams{}, 11);
  PackRegion region = PackRegion::trapezoid(0.0, 0.0, 0.3, 0.2, 0.08, 0.0, 0.13);
  region.periodic_y = false;
  BallastPackParams p;  // default stone (E = 5e9 Pa), rest test and pour controls
  p.boundary_material = p.stone;
  p.pour_friction = 0.1;
  p.shoulders = Shoulders::Held;
  p.seed = 2;
  auto floor =
      std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 1);
  const BallastPack pack = pack_ballast(lib, SieveGradation::en13450_31_5_50(), region, floor, p);
  const auto& r = pack.report;
  ASSERT_TRUE(r.settled) << r.rest_failures;
  EXPECT_TRUE(r.rest.at_rest(p.rest)) << r.rest.describe();
  EXPECT_LT(std::abs(r.rest.reaction_error()), 0.005);
  EXPECT_GT(r.clumps, 10);
  EXPECT_GT(r.porosity, 0.25);
  EXPECT_LT(r.porosity, 0.55);
  const auto walls = side_walls(region, 1);
  for (const auto& c : pack.clumps) {
    const ClumpTemplate& t = pack.templates[static_cast<std::size_t>(c.template_id)];
    for (std::size_t i = 0; i < t.size(); ++i) {
      const Eigen::Vector3d x = c.position + c.orientation * t.positions[i];
      for (const auto& w : walls)  // contact overlaps only: micrometres
        EXPECT_GT((x - w->point()).dot(w->normal()), t.radii[i] - 1e-4);
    }
    EXPECT_LE(c.position.z(), 0.08);
  }
  EXPECT_LT(r.max_overlap_ratio, 0.05);
}

// trim_inside_sides keeps a clump exactly when its centre is inside the
// profile and every sphere clears both slopes by its radius (no overlap with
// a held shoulder's wall), in input order.
TEST(Packing, TrimInsideSidesKeepsOnlyWholeClumps) {
  const PackRegion region = PackRegion::reference_slice();
  const double r = 0.02;
  // Two spheres 0.03 m apart along x.
  const std::vector<ClumpTemplate> templates{ClumpTemplate::from_principal(
      {{-0.015, 0, 0}, {0.015, 0, 0}}, {r, r}, 1.0, Eigen::Vector3d(1, 1, 1))};
  std::vector<PackedClump> grid;
  for (int i = 0; i < 230; ++i)
    for (int k = 0; k < 31; ++k) {
      PackedClump c;
      c.position = Eigen::Vector3d(-0.1 + 0.01 * (i + 0.37), 0.1, 0.01 * (k + 0.37));
      grid.push_back(c);
    }
  const auto kept = trim_inside_sides(grid, templates, region);
  const double cosine = 0.3 / std::hypot(0.3, 0.25);
  auto clears = [&](const Eigen::Vector3d& x) {
    // Distance to the nearer slope: (half-width at z - |x - 1|) cos.
    return ((1.0 - 0.25 * x.z() / 0.3) - std::abs(x.x() - 1.0)) * cosine >= r;
  };
  std::size_t expected = 0;
  for (const auto& c : grid) {
    const bool in = region.contains_xz(c.position.x(), c.position.z()) &&
                    clears(c.position + Eigen::Vector3d(0.015, 0, 0)) &&
                    clears(c.position - Eigen::Vector3d(0.015, 0, 0));
    expected += in ? 1 : 0;
  }
  EXPECT_EQ(kept.size(), expected);
  EXPECT_LT(kept.size(), trim_to_profile(grid, region).size());
  for (const auto& c : kept) {
    EXPECT_TRUE(clears(c.position + Eigen::Vector3d(0.015, 0, 0)));
    EXPECT_TRUE(clears(c.position - Eigen::Vector3d(0.015, 0, 0)));
  }
}
