// The track section's bed with cribs (issue 21, DESIGN.md §9): the region
// cut for the layer, the half profile's symmetry plane, the spec's errors,
// and a two-sleeper section built as a track is.
#include "trackbed/granular/crib_bed.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "trackbed/granular/walls.hpp"

using namespace trackbed::granular;
using ::testing::HasSubstr;

namespace {

// The test section: a half trapezoid (bottom x = 0.04 to 0.24 m, top x = 0.10
// to 0.24 m, 0.15 m high, the centre line x = 0.24 m its symmetry plane) over
// y = 0 to 0.28 m, and two sleepers 0.05 m wide and 0.08 m high from x = 0.12 m
// to the centre line at y = 0.07 and 0.21 m, on a 0.06 m layer: cribs of 0.09
// m, about three of the library's stones (mean equivalent diameter 0.025 m).
// The sleepers rest on the layer's highest stones, which stand up to ~0.01 m
// above the cut (its clumps' centres lie below it), so the top level is 0.15 m.
CribBedSpec test_section() {
  CribBedSpec spec;
  spec.region.profile = {{0.04, 0.0}, {0.24, 0.0}, {0.24, 0.15}, {0.10, 0.15}};
  spec.region.y_min = 0.0;
  spec.region.y_max = 0.28;
  spec.region.periodic_y = false;
  spec.region.symmetry_x_max = true;
  spec.layer_height = 0.06;
  spec.sleepers = {{0.12, 0.24, 0.07, 0.05, 0.08}, {0.12, 0.24, 0.21, 0.05, 0.08}};
  return spec;
}

BallastPackParams test_params() {
  BallastPackParams p;
  p.stone.youngs_modulus = 1e7;  // softened: a 22x larger step; the geometry is tested
  p.boundary_material = p.stone;
  p.pour_friction = 0.1;
  p.shoulders = Shoulders::Held;
  p.seed = 3;
  p.threads = 2;
  return p;
}

TemplateLibrary test_library() {
  return generate_template_library(8, SieveGradation::en13450_31_5_50(), ShapeStatistics{},
                                   ClumpGenerationParams{}, 11);
}

std::shared_ptr<PlaneWall> test_floor() {
  return std::make_shared<PlaneWall>("floor", Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), 1);
}

struct Sphere {
  Eigen::Vector3d x;
  double r;
};

std::vector<Sphere> spheres_of(const CribBed& bed) {
  std::vector<Sphere> out;
  for (const auto& c : bed.clumps) {
    const ClumpTemplate& t = bed.templates[static_cast<std::size_t>(c.template_id)];
    for (std::size_t i = 0; i < t.size(); ++i)
      out.push_back({c.position + c.orientation * t.positions[i], t.radii[i]});
  }
  return out;
}

// Signed distance [m] from x to the box [lo, hi] (negative inside).
double box_distance(const Eigen::Vector3d& x, const Eigen::Vector3d& lo,
                    const Eigen::Vector3d& hi) {
  const Eigen::Vector3d out = (lo - x).cwiseMax(x - hi).cwiseMax(0.0);
  if (out.squaredNorm() > 0.0) return out.norm();
  return -std::min((x - lo).minCoeff(), (hi - x).minCoeff());
}

std::string expect_throw_message(const CribBedSpec& spec) {
  try {
    (void)pack_crib_bed(test_library(), SieveGradation::en13450_31_5_50(), spec, test_floor(),
                        test_params());
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  ADD_FAILURE() << "no std::invalid_argument";
  return "";
}

}  // namespace

// The layer's region: the trapezoid (bottom 2.0 m, top 1.5 m, 0.3 m) cut at
// z = 0.12 m has the corners of the trapezoid 0.12 m high, whose slopes lie
// 0.25 x 0.12 / 0.3 = 0.1 m in at the cut; a cut through nothing but the
// floor and the slopes leaves four corners.
TEST(CribBed, RegionBelowIsTheProfileUnderTheCut) {
  PackRegion r = PackRegion::reference_slice();
  r.periodic_y = false;
  const PackRegion below = region_below(r, 0.12);
  ASSERT_EQ(below.profile.size(), 4u);
  const std::vector<Eigen::Vector2d> expected{{0.0, 0.0}, {2.0, 0.0}, {1.9, 0.12}, {0.1, 0.12}};
  for (std::size_t i = 0; i < 4; ++i) EXPECT_LT((below.profile[i] - expected[i]).norm(), 1e-15);
  EXPECT_EQ(below.periodic_y, false);
  EXPECT_NEAR(below.volume(), 0.12 * (2.0 + 1.8) / 2 * 0.23, 1e-15);
  // A half profile keeps its symmetry edge exactly vertical.
  const CribBedSpec spec = test_section();
  const PackRegion half = region_below(spec.region, 0.06);
  ASSERT_EQ(half.profile.size(), 4u);
  EXPECT_EQ(half.profile[1].x(), 0.24);
  EXPECT_EQ(half.profile[2].x(), 0.24);
  EXPECT_TRUE(half.symmetry_x_max);
  EXPECT_THROW((void)region_below(r, 0.3), std::invalid_argument);
  EXPECT_THROW((void)region_below(r, 0.0), std::invalid_argument);
}

// A half trapezoid with symmetry_x_max: one held shoulder (the slope) and the
// symmetry plane x = x_max facing -x; trim_inside_sides clears the slope
// alone. The same profile without the flag keeps its vertical edge as a
// shoulder, as every region did before the flag.
TEST(CribBed, HalfTrapezoidHasOneShoulderAndASymmetryPlane) {
  PackRegion r = test_section().region;
  const auto walls = side_walls(r, 1);
  ASSERT_EQ(walls.size(), 1u);
  // The slope from (0.10, 0.15) down to (0.04, 0): inward normal (0.15, 0, -0.06) / |.|.
  EXPECT_NEAR(walls[0]->normal().x(), 0.15 / std::hypot(0.15, 0.06), 1e-15);
  EXPECT_NEAR(walls[0]->normal().z(), -0.06 / std::hypot(0.15, 0.06), 1e-15);
  const auto sym = symmetry_wall(r, 2);
  ASSERT_TRUE(sym);
  EXPECT_EQ(sym->normal(), -Eigen::Vector3d::UnitX());
  EXPECT_EQ(sym->point().x(), 0.24);
  EXPECT_EQ(sym->material(), 2);
  // A clump touching the symmetry plane is kept; one touching the slope is not.
  const std::vector<ClumpTemplate> templates{
      ClumpTemplate::from_principal({{0.0, 0.0, 0.0}}, {0.01}, 1.0, Eigen::Vector3d(1, 1, 1))};
  const std::vector<PackedClump> clumps{{0, {0.235, 0.1, 0.05}, Eigen::Quaterniond::Identity()},
                                        {0, {0.065, 0.1, 0.05}, Eigen::Quaterniond::Identity()}};
  const auto kept = trim_inside_sides(clumps, templates, r);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_EQ(kept[0].position.x(), 0.235);
  r.symmetry_x_max = false;
  EXPECT_EQ(side_walls(r, 1).size(), 2u);
  EXPECT_FALSE(symmetry_wall(r, 2));
  EXPECT_TRUE(trim_inside_sides(clumps, templates, r).empty());
  // The flag needs a vertical edge at the largest x.
  PackRegion full = PackRegion::reference_slice();
  full.symmetry_x_max = true;
  EXPECT_THROW(full.validate(), std::invalid_argument);
}

// Clear errors, each naming the parameter, its value and the fix, before
// anything is poured.
TEST(CribBed, SpecErrorsNameTheParameterAndTheFix) {
  CribBedSpec s = test_section();
  s.sleepers[1].x_min = -0.05;  // beyond the shoulder
  std::string m = expect_throw_message(s);
  EXPECT_THAT(m, HasSubstr("sleepers[1]"));
  EXPECT_THAT(m, HasSubstr("outside the region"));
  EXPECT_THAT(m, HasSubstr("-0.05"));
  s = test_section();
  s.sleepers[0].y_centre = 0.27;  // sticks out of the section's end
  m = expect_throw_message(s);
  EXPECT_THAT(m, HasSubstr("sleepers[0]"));
  EXPECT_THAT(m, HasSubstr("outside the region's y"));
  s = test_section();
  s.sleepers[1].y_centre = 0.10;  // overlaps sleepers[0] by 0.02 m
  m = expect_throw_message(s);
  EXPECT_THAT(m, HasSubstr("sleepers[0]"));
  EXPECT_THAT(m, HasSubstr("sleepers[1]"));
  EXPECT_THAT(m, HasSubstr("overlap"));
  s = test_section();
  s.layer_height = 0.15;  // the region's top
  m = expect_throw_message(s);
  EXPECT_THAT(m, HasSubstr("layer_height = 0.15"));
  EXPECT_THAT(m, HasSubstr("below the top"));
  s = test_section();
  s.region.periodic_y = true;
  m = expect_throw_message(s);
  EXPECT_THAT(m, HasSubstr("periodic_y"));
}

// The two-sleeper half section built as a track is. At the end: no sphere
// penetrates a sleeper by more than 5 % of its radius; each sleeper's bottom
// rests on ballast (the highest sphere top under its footprint within a mean
// sphere radius of it); the crib between the sleepers is as dense as the
// layer under them, measured the same way (whole boxes, walls included),
// within 0.05 (an empty crib has porosity 1, a half-filled one ~0.7); no
// clump centre lies above the top level or on a sleeper; no sphere crosses
// the symmetry plane by more than a contact's overlap; the bed is at rest.
TEST(CribBed, SlowTwoSleeperHalfSectionFillsItsCribs) {
  const CribBedSpec spec = test_section();
  const auto t0 = std::chrono::steady_clock::now();
  const CribBed bed = pack_crib_bed(test_library(), SieveGradation::en13450_31_5_50(), spec,
                                    test_floor(), test_params());
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto& r = bed.report;
  std::printf(
      "crib bed: %d clumps (%d in the layer, %d poured above it), %d spheres, crib porosity "
      "%.4f, layer porosity %.4f, layer core porosity of step 1 %.4f, %lld steps, %.1f s wall\n",
      r.clumps, bed.layer.clumps, bed.crib_poured, r.spheres, bed.crib_porosity, bed.layer_porosity,
      bed.layer.porosity, static_cast<long long>(r.steps), wall);
  ASSERT_TRUE(r.settled) << r.rest_failures;
  EXPECT_TRUE(bed.layer.settled) << bed.layer.rest_failures;
  EXPECT_LT(std::abs(r.rest.reaction_error()), 0.005);
  ASSERT_EQ(bed.sleeper_centres.size(), 2u);
  const std::vector<Sphere> spheres = spheres_of(bed);
  double mean_radius = 0.0;
  for (const auto& s : spheres) mean_radius += s.r;
  mean_radius /= static_cast<double>(spheres.size());
  const double top_level = 0.15;
  for (std::size_t k = 0; k < 2; ++k) {
    const SleeperBlock& b = spec.sleepers[k];
    const Eigen::Vector3d c = bed.sleeper_centres[k];
    EXPECT_DOUBLE_EQ(c.x(), 0.18);
    EXPECT_EQ(c.y(), b.y_centre);
    const Eigen::Vector3d half(0.06, 0.025, 0.04);
    const Eigen::Vector3d lo = c - half, hi = c + half;
    double highest = -std::numeric_limits<double>::infinity();
    double deepest = -std::numeric_limits<double>::infinity();  // penetration / radius
    for (const auto& s : spheres) {
      // (a) no penetration beyond a contact's overlap.
      deepest = std::max(deepest, 1.0 - box_distance(s.x, lo, hi) / s.r);
      // (b) the highest sphere top under the footprint.
      const double dx = std::max({lo.x() - s.x.x(), 0.0, s.x.x() - hi.x()});
      const double dy = std::max({lo.y() - s.x.y(), 0.0, s.x.y() - hi.y()});
      const double d = std::hypot(dx, dy);
      if (d < s.r && s.x.z() < lo.z())
        highest = std::max(highest, s.x.z() + std::sqrt(s.r * s.r - d * d));
    }
    std::printf(
        "sleeper %zu: bottom %.5f m, highest sphere top under it %.5f m, deepest "
        "penetration %.4f radii\n",
        k, lo.z(), highest, deepest);
    EXPECT_LT(deepest, 0.05) << "sleeper " << k;
    EXPECT_NEAR(highest, lo.z(), mean_radius) << "sleeper " << k;
    // The sleeper's top near the top level (it was laid on the 0.06 m layer).
    EXPECT_NEAR(hi.z(), top_level, 2.0 * mean_radius);
  }
  // (c) the crib between the sleepers, recomputed: y from 0.095 to 0.185 m,
  // x over the sleepers, z from the higher bottom to half a mean stone
  // diameter below the lower top.
  const double z_lo = std::max(bed.sleeper_centres[0].z(), bed.sleeper_centres[1].z()) - 0.04;
  const double z_hi = std::min({bed.sleeper_centres[0].z(), bed.sleeper_centres[1].z()}) + 0.04;
  std::vector<Eigen::Vector3d> xs;
  std::vector<double> rs;
  for (const auto& s : spheres) {
    xs.push_back(s.x);
    rs.push_back(s.r);
  }
  double mean_diameter = 0.0;
  for (const auto& sh : test_library().shapes) mean_diameter += sh.equivalent_diameter();
  mean_diameter /= static_cast<double>(test_library().shapes.size());
  // Half a mean stone diameter below the top: the trimmed surface's roughness.
  const Eigen::Vector3d clo(0.12, 0.095, z_lo),
      chi(0.24, 0.185, std::min(z_hi, top_level) - 0.5 * mean_diameter);
  const double crib =
      1.0 - solid_volume_in_box(xs, rs, clo, chi, 0.1 * mean_diameter) / (chi - clo).prod();
  EXPECT_NEAR(crib, bed.crib_porosity, 1e-12);
  const double bottom = std::min(bed.sleeper_centres[0].z(), bed.sleeper_centres[1].z()) - 0.04;
  const Eigen::Vector3d llo(0.12, 0.0, 0.0), lhi(0.24, 0.28, bottom);
  const double layer =
      1.0 - solid_volume_in_box(xs, rs, llo, lhi, 0.1 * mean_diameter) / (lhi - llo).prod();
  EXPECT_NEAR(layer, bed.layer_porosity, 1e-12);
  EXPECT_NEAR(bed.crib_porosity, bed.layer_porosity, 0.05);
  EXPECT_GT(bed.crib_porosity, 0.30);
  EXPECT_LT(bed.crib_porosity, 0.55);
  // (d) nothing above the top level; (f) nothing across the symmetry plane.
  for (const auto& c : bed.clumps) {
    EXPECT_LE(c.position.z(), top_level);
    for (std::size_t k = 0; k < 2; ++k)  // and none lies on a sleeper
      EXPECT_FALSE(std::abs(c.position.x() - 0.18) <= 0.06 &&
                   std::abs(c.position.y() - spec.sleepers[k].y_centre) <= 0.025 &&
                   c.position.z() > bed.sleeper_centres[k].z());
  }
  double beyond = 0.0;  // the deepest overlap with the symmetry plane / radius
  for (const auto& s : spheres) beyond = std::max(beyond, (s.x.x() + s.r - 0.24) / s.r);
  std::printf("deepest overlap with the symmetry plane: %.4f radii\n", beyond);
  EXPECT_LT(beyond, 0.05);  // a contact's overlap, not a crossing
  for (const auto& c : bed.clumps) EXPECT_LT(c.position.x(), 0.24);
  // Nor the held shoulder's plane.
  const auto shoulder = side_walls(spec.region, 1);
  ASSERT_EQ(shoulder.size(), 1u);
  double across = 0.0;  // the deepest overlap with it / radius
  for (const auto& s : spheres)
    across = std::max(across, 1.0 - (s.x - shoulder[0]->point()).dot(shoulder[0]->normal()) / s.r);
  std::printf("deepest overlap with the shoulder: %.4f radii\n", across);
  EXPECT_LT(across, 0.05);
  EXPECT_LT(r.max_overlap_ratio, 0.05);
  EXPECT_GT(bed.crib_poured, 0);
  EXPECT_EQ(r.clumps, static_cast<int>(bed.clumps.size()));
}

// The two-stiffness pour (BallastPackParams::pour_youngs_modulus), as the
// shipped section presets pour: the stones 10x softer in the layer's and the
// cribs' pours, at a sqrt(10) longer step; the settles after them at the
// stones' own stiffness and step. The bed handed on is at rest
// at that stiffness, its overlaps a contact's, its cribs and layer as porous
// as a bed poured stiff (the test above's band). The softening is the
// presets' in effect: the impact overlap goes as (rho v^2 / E)^(2/5), and
// these stones fall at ~1.7 m/s at 1e7 Pa as theirs at ~4 m/s at 5e7 Pa
// (about 7 % of a radius); softer, clumps interpenetrate and lock.
TEST(CribBed, SlowTwoStiffnessPourEndsAtRestAtTheStonesOwnStiffness) {
  const CribBedSpec spec = test_section();
  BallastPackParams p = test_params();
  p.stone.youngs_modulus = 1e8;
  p.boundary_material = p.stone;
  p.pour_youngs_modulus = 1e7;
  std::vector<PackProgress> seen;
  p.progress = [&](const PackProgress& pr) { seen.push_back(pr); };
  const CribBed bed =
      pack_crib_bed(test_library(), SieveGradation::en13450_31_5_50(), spec, test_floor(), p);
  const auto& r = bed.report;
  // The cribs' four phases in order, the stiffening between the soft pour and the
  // stiff settles; the bound on the end (each phase's own: a soft one's
  // sqrt(10) x settle_duration) never grows and is never passed.
  std::vector<std::string> phases;
  std::vector<PackProgress> cribs;
  for (const auto& pr : seen)
    if (pr.phase.rfind("cribs: ", 0) == 0) {
      cribs.push_back(pr);
      if (phases.empty() || phases.back() != pr.phase) phases.push_back(pr.phase);
    }
  EXPECT_EQ(phases, (std::vector<std::string>{"cribs: pour", "cribs: stiffen", "cribs: settle",
                                              "cribs: final settle"}));
  for (std::size_t i = 1; i < cribs.size(); ++i) {
    EXPECT_LE(cribs[i].time_bound, cribs[i - 1].time_bound) << cribs[i].phase;
    EXPECT_LE(cribs[i].time, cribs[i].time_bound) << cribs[i].phase;
  }
  ASSERT_FALSE(cribs.empty());
  EXPECT_DOUBLE_EQ(cribs.back().time, r.simulated_time);
  std::printf(
      "two-stiffness crib bed: %d clumps, crib porosity %.4f, layer porosity %.4f, "
      "%lld steps, pour step %.4g s, final step %.4g s\n",
      r.clumps, bed.crib_porosity, bed.layer_porosity, static_cast<long long>(r.steps),
      r.pour_time_step, r.time_step);
  ASSERT_TRUE(r.settled) << r.rest_failures;
  EXPECT_TRUE(bed.layer.settled) << bed.layer.rest_failures;
  EXPECT_LT(std::abs(r.rest.reaction_error()), 0.005);
  // The step goes as sqrt(density / E) x the smallest radius (eq. 7-8), which
  // every one of the 8 templates brings to the trimmed bed too.
  EXPECT_NEAR(r.pour_time_step / r.time_step, std::sqrt(10.0), 1e-9);
  EXPECT_NEAR(bed.layer.pour_time_step / bed.layer.time_step, std::sqrt(10.0), 1e-9);
  EXPECT_LT(r.max_overlap_ratio, 0.05);
  EXPECT_NEAR(bed.crib_porosity, bed.layer_porosity, 0.05);
  EXPECT_GT(bed.crib_porosity, 0.30);
  EXPECT_LT(bed.crib_porosity, 0.55);
  EXPECT_GT(bed.crib_poured, 0);
}

// (e) The same seed and thread count give the same bed bit for bit (each
// phase cut short at 0.2 s: every step of the process is still taken).
// The second bed is built in the three parts a caller that keeps the layer and
// the poured cribs uses (the app caches both): the same bed, bit for bit, as
// pack_crib_bed's.
TEST(CribBed, SlowSameSeedSameBedBitForBitAlsoFromAKeptLayerAndPour) {
  const CribBedSpec spec = test_section();
  const TemplateLibrary lib = test_library();
  BallastPackParams p = test_params();
  p.max_settle_time = 0.2;
  const SieveGradation g = SieveGradation::en13450_31_5_50();
  const CribBed a = pack_crib_bed(lib, g, spec, test_floor(), p);
  const BallastPack layer = pack_crib_layer(lib, g, spec, test_floor(), p);
  const BallastPack kept = layer;  // as a cache gives it back
  const CribPour pour = pour_cribs_on(kept, lib, g, spec, test_floor(), p);
  const CribPour kept_pour = pour;  // as a cache gives it back
  const CribBed b = settle_cribs(kept_pour, lib, g, spec, test_floor(), p);
  // A pour of another number of sleepers is refused, naming what to give.
  CribBedSpec fewer = spec;
  fewer.sleepers.pop_back();
  try {
    (void)settle_cribs(kept_pour, lib, g, fewer, test_floor(), p);
    ADD_FAILURE() << "a pour of other sleepers was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("pour_cribs_on"), std::string::npos) << e.what();
  }
  EXPECT_EQ(a.layer.steps, layer.report.steps);
  EXPECT_EQ(a.report.simulated_time, b.report.simulated_time);
  // A layer from another library is refused, naming what to give.
  TemplateLibrary other = lib;
  other.shapes.pop_back();
  try {
    (void)pack_cribs_on(kept, other, g, spec, test_floor(), p);
    ADD_FAILURE() << "a layer of other templates was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("pack_crib_layer"), std::string::npos) << e.what();
  }
  EXPECT_GT(a.crib_poured, 0);
  ASSERT_EQ(a.clumps.size(), b.clumps.size());
  for (std::size_t i = 0; i < a.clumps.size(); ++i) {
    EXPECT_EQ(a.clumps[i].template_id, b.clumps[i].template_id);
    EXPECT_EQ(a.clumps[i].position, b.clumps[i].position);
    EXPECT_EQ(a.clumps[i].orientation.coeffs(), b.clumps[i].orientation.coeffs());
  }
  for (std::size_t k = 0; k < a.sleeper_centres.size(); ++k)
    EXPECT_EQ(a.sleeper_centres[k], b.sleeper_centres[k]);
  EXPECT_EQ(a.crib_porosity, b.crib_porosity);
  EXPECT_EQ(a.layer_porosity, b.layer_porosity);
  EXPECT_EQ(a.report.profile_porosity, b.report.profile_porosity);
  EXPECT_EQ(a.report.phases_not_at_rest, b.report.phases_not_at_rest);
  EXPECT_EQ(a.report.steps, b.report.steps);
}
