// Sphere growth inside random convex polyhedra (DESIGN.md §3.1 steps 2-3; issue 5 tests).
#include "trackbed/granular/sphere_growth.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "trackbed/granular/clump_shape.hpp"

using namespace trackbed::granular;

namespace {
const Eigen::Vector3d kDims(0.056, 0.04, 0.027);  // a stone of 40 mm sieve size
}

TEST(SphereGrowth, EverySphereInsideThePolyhedron) {
  for (int seed = 0; seed < 10; ++seed) {
    ShapeRandom rng(ShapeRandom::child_seed(5, seed));
    const ConvexPolyhedron poly =
        random_convex_polyhedron(kDims.x(), kDims.y(), kDims.z(), {}, rng);
    SphereGrowthParams p;
    p.target_spheres = 10;
    const GrownSpheres g = grow_spheres(poly, kDims, p);
    ASSERT_FALSE(g.centre.empty());
    for (std::size_t i = 0; i < g.centre.size(); ++i) {
      // Inside to round-off: n.c + r <= d for every face.
      EXPECT_LE(poly.protrusion(g.centre[i], g.radius[i]), 1e-12 * kDims.x());
      EXPECT_GT(g.radius[i], 0.0);
    }
  }
}

// With a protrusion tolerance t (fraction of c) the spheres reach out to t c
// beyond the faces and no further, and the clump grows.
TEST(SphereGrowth, ProtrusionStaysWithinTolerance) {
  for (int seed = 0; seed < 6; ++seed) {
    ShapeRandom rng(ShapeRandom::child_seed(6, seed));
    const ConvexPolyhedron poly =
        random_convex_polyhedron(kDims.x(), kDims.y(), kDims.z(), {}, rng);
    SphereGrowthParams p;
    const GrownSpheres inside = grow_spheres(poly, kDims, p);
    p.protrusion_tolerance = 0.05;
    const GrownSpheres out = grow_spheres(poly, kDims, p);
    const double t = 0.05 * kDims.z();
    double worst = 0.0;
    for (std::size_t i = 0; i < out.centre.size(); ++i)
      worst = std::max(worst, poly.protrusion(out.centre[i], out.radius[i]));
    EXPECT_LE(worst, t * (1.0 + 1e-9));
    EXPECT_GT(worst, 0.9 * t);  // the spheres do use the tolerance
    const double v_in = sphere_union_mass_properties(inside.centre, inside.radius, 1.0).volume;
    const double v_out = sphere_union_mass_properties(out.centre, out.radius, 1.0).volume;
    EXPECT_GT(v_out, v_in);
  }
}

// Documented lower bounds of the volume ratio (clump / polyhedron); the
// measured minima over 20 stones were 0.61, 0.69 and 0.77, the means 0.66,
// 0.74 and 0.81 (spacing 0.45, 24-point hulls; docs/notes/clumps.md). The
// first version (spacing 0.6, 14-point hulls) had minima 0.53, 0.61, 0.70.
TEST(SphereGrowth, VolumeRatioAboveDocumentedBound) {
  const std::pair<int, double> cases[] = {{6, 0.58}, {10, 0.66}, {20, 0.75}};
  for (const auto& [n, bound] : cases) {
    double sum = 0.0;
    for (int seed = 0; seed < 8; ++seed) {
      ShapeRandom rng(ShapeRandom::child_seed(42, seed));
      ClumpGenerationParams p;
      p.growth.target_spheres = n;
      const ClumpShape s = generate_clump(kDims, p, rng);
      SCOPED_TRACE(testing::Message() << "N = " << n << " seed " << seed);
      EXPECT_GT(s.quality.volume_ratio, bound);
      EXPECT_LE(s.quality.volume_ratio, 1.0 + 1e-3);
      EXPECT_TRUE(s.quality.converged);
      EXPECT_NEAR(s.quality.spheres, n, 0.34 * n);  // lattice count closest to N, minus drops
      sum += s.quality.volume_ratio;
    }
    // More spheres fill better on average.
    EXPECT_GT(sum / 8.0, bound + 0.05);
  }
}

TEST(SphereGrowth, SameSeedSameClumpBitForBit) {
  ClumpGenerationParams p;
  p.growth.target_spheres = 7;
  ShapeRandom r1(2024), r2(2024), r3(2025);
  const ClumpShape a = generate_clump(kDims, p, r1);
  const ClumpShape b = generate_clump(kDims, p, r2);
  const ClumpShape c = generate_clump(kDims, p, r3);
  ASSERT_EQ(a.centre.size(), b.centre.size());
  for (std::size_t i = 0; i < a.centre.size(); ++i) {
    EXPECT_EQ(a.centre[i], b.centre[i]);  // exact equality: bit for bit
    EXPECT_EQ(a.radius[i], b.radius[i]);
  }
  EXPECT_EQ(a.volume, b.volume);
  EXPECT_EQ(a.inertia_per_density, b.inertia_per_density);
  EXPECT_NE(a.volume, c.volume);
}

TEST(SphereGrowth, MinimumRadiusDropsSmallSpheresAndReportsEffect) {
  ShapeRandom rng(99);
  ClumpGenerationParams p;
  p.growth.target_spheres = 20;
  p.growth.min_radius_fraction = 0.0;
  ShapeRandom rng2 = rng;
  const ClumpShape all = generate_clump(kDims, p, rng);
  p.growth.min_radius_fraction = 0.9;
  const ClumpShape cut = generate_clump(kDims, p, rng2);
  EXPECT_GT(cut.quality.dropped_spheres, 0);
  EXPECT_EQ(cut.quality.spheres + cut.quality.dropped_spheres,
            all.quality.spheres + all.quality.dropped_spheres);
  // The reported loss is the real one, measured against the undropped clump.
  EXPECT_NEAR(cut.quality.dropped_volume_fraction, (all.volume - cut.volume) / all.volume, 2e-3);
  double mean = 0.0;
  for (double r : cut.radius) mean += r;
  mean /= static_cast<double>(cut.radius.size());
  const double smallest = *std::min_element(cut.radius.begin(), cut.radius.end());
  EXPECT_GT(smallest, 0.5 * mean);
}

TEST(SphereGrowth, ClumpStoredInPrincipalFrameWithSizesOfThePolyhedron) {
  ShapeRandom rng(3);
  const ClumpShape s = generate_clump(kDims, {}, rng);
  const MassProperties mp = sphere_union_mass_properties(s.centre, s.radius, 1.0);
  EXPECT_LT(mp.centre_of_mass.norm(), 1e-4 * kDims.x());
  EXPECT_NEAR(std::abs(mp.principal_axes(0, 0)), 1.0, 1e-4);
  EXPECT_NEAR(std::abs(mp.principal_axes(1, 1)), 1.0, 1e-4);
  for (int k = 0; k < 3; ++k) {
    EXPECT_LE(s.quality.principal_extent[k], s.quality.dims[k] * 1.02);
    EXPECT_GT(s.quality.principal_extent[k], s.quality.dims[k] * 0.6);
  }
  EXPECT_LT(s.quality.relative_protrusion, 1e-9);
  EXPECT_NEAR(s.polyhedron.volume() * s.quality.volume_ratio, s.volume, 1e-9 * s.volume);
}

TEST(SphereGrowth, RejectsBadParams) {
  ShapeRandom rng(1);
  const ConvexPolyhedron poly = random_convex_polyhedron(0.05, 0.04, 0.03, {}, rng);
  SphereGrowthParams p;
  p.target_spheres = 0;
  EXPECT_THROW(grow_spheres(poly, kDims, p), std::invalid_argument);
  p = {};
  p.spacing = 1.5;
  EXPECT_THROW(grow_spheres(poly, kDims, p), std::invalid_argument);
  p = {};
  p.protrusion_tolerance = -0.01;
  EXPECT_THROW(grow_spheres(poly, kDims, p), std::invalid_argument);
}
