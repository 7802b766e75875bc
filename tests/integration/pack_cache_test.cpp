// The cache points of a section's pour (app/pack_cache.hpp), the layer and the
// cribs poured: every field back bit for bit, the templates the library's, a
// truncated file refused.
#include "trackbed/app/pack_cache.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <stdexcept>
#include <string>

#include <trackbed/granular/clump_template.hpp>
#include <trackbed/granular/gradation.hpp>

using namespace trackbed;
using namespace trackbed::granular;

namespace {

// A report whose every field has a value of its own, no default's (a swapped
// pair of fields would show); `k` shifts them, so that two reports differ.
BallastPackReport distinct_report(double k) {
  BallastPackReport r;
  r.clumps = 11;
  r.spheres = 67;
  r.mass = 12.5;
  r.porosity = 0.371;
  r.profile_porosity = 0.402;
  r.coordination_number = 7.25;
  r.sieve = {0.0224, 0.0315, 0.04};
  r.passing = {0.01, 0.2, 0.6};
  r.target_passing = {0.0, 0.15, 0.5};
  r.floor_reaction = {1.5, -2.5, 122.6};
  r.weight = 122.625;
  r.max_overlap_ratio = 0.0031;
  r.poured_clumps = 13;
  r.settled = true;
  r.rest.kinetic_energy_ratio = 3e-7;
  r.rest.unbalanced_force_ratio = 0.004;
  r.rest.max_speed = 0.0011;
  r.rest.fastest_clump = 9;
  r.rest.fastest_position = {0.4, 0.5, 0.6};
  r.rest.support_reaction = 122.5;
  r.rest.supported_load = 122.6;
  r.rest_failures = "none";
  r.phases_not_at_rest = "pour, settle against the walls";
  r.porosity_before_vibration = 0.45;
  r.simulated_time = 3.25;
  r.steps = 1234567890123 + static_cast<std::int64_t>(k);
  r.time_step = 4.9e-6;
  r.pour_time_step = 4.9e-5;
  r.mass += k;
  r.porosity += 0.01 * k;
  r.simulated_time += k;
  return r;
}

void expect_same_report(const BallastPackReport& q, const BallastPackReport& r) {
  EXPECT_EQ(q.clumps, r.clumps);
  EXPECT_EQ(q.spheres, r.spheres);
  EXPECT_EQ(q.mass, r.mass);
  EXPECT_EQ(q.porosity, r.porosity);
  EXPECT_EQ(q.profile_porosity, r.profile_porosity);
  EXPECT_EQ(q.coordination_number, r.coordination_number);
  EXPECT_EQ(q.sieve, r.sieve);
  EXPECT_EQ(q.passing, r.passing);
  EXPECT_EQ(q.target_passing, r.target_passing);
  EXPECT_EQ(q.floor_reaction, r.floor_reaction);
  EXPECT_EQ(q.weight, r.weight);
  EXPECT_EQ(q.max_overlap_ratio, r.max_overlap_ratio);
  EXPECT_EQ(q.poured_clumps, r.poured_clumps);
  EXPECT_EQ(q.settled, r.settled);
  EXPECT_EQ(q.rest.kinetic_energy_ratio, r.rest.kinetic_energy_ratio);
  EXPECT_EQ(q.rest.unbalanced_force_ratio, r.rest.unbalanced_force_ratio);
  EXPECT_EQ(q.rest.max_speed, r.rest.max_speed);
  EXPECT_EQ(q.rest.fastest_clump, r.rest.fastest_clump);
  EXPECT_EQ(q.rest.fastest_position, r.rest.fastest_position);
  EXPECT_EQ(q.rest.support_reaction, r.rest.support_reaction);
  EXPECT_EQ(q.rest.supported_load, r.rest.supported_load);
  EXPECT_EQ(q.rest_failures, r.rest_failures);
  EXPECT_EQ(q.phases_not_at_rest, r.phases_not_at_rest);
  EXPECT_EQ(q.porosity_before_vibration, r.porosity_before_vibration);
  EXPECT_EQ(q.simulated_time, r.simulated_time);
  EXPECT_EQ(q.steps, r.steps);
  EXPECT_EQ(q.time_step, r.time_step);
  EXPECT_EQ(q.pour_time_step, r.pour_time_step);
}

}  // namespace

TEST(PackCache, EveryFieldComesBackBitForBit) {
  const TemplateLibrary lib = generate_template_library(
      3, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, ClumpGenerationParams{}, 5);
  const double density = 2545.0;
  BallastPack a;
  for (const auto& sh : lib.shapes) {
    a.templates.push_back(to_clump_template(sh, density, 0));
    a.template_sieve.push_back(sh.sieve_size);
  }
  // Values no default has, each field its own (a swapped pair would show).
  a.clumps.push_back({2, {0.1, 0.2, 0.3}, Eigen::Quaterniond(0.5, 0.5, -0.5, 0.5)});
  a.clumps.push_back({0, {1.0 / 3.0, -2.5, 7.0}, Eigen::Quaterniond(0.6, 0.0, 0.8, 0.0)});
  a.report = distinct_report(0.0);

  core::ByteWriter w;
  app::write_ballast_pack(w, a);
  core::ByteReader rd(w.bytes(), "the test's layer");
  const BallastPack b = app::read_ballast_pack(rd, lib, density);

  ASSERT_EQ(b.templates.size(), a.templates.size());
  for (std::size_t k = 0; k < a.templates.size(); ++k) {
    EXPECT_EQ(b.templates[k].mass, a.templates[k].mass);
    EXPECT_EQ(b.templates[k].radii, a.templates[k].radii);
    EXPECT_EQ(b.template_sieve[k], a.template_sieve[k]);
  }
  ASSERT_EQ(b.clumps.size(), a.clumps.size());
  for (std::size_t k = 0; k < a.clumps.size(); ++k) {
    EXPECT_EQ(b.clumps[k].template_id, a.clumps[k].template_id);
    EXPECT_EQ(b.clumps[k].position, a.clumps[k].position);
    EXPECT_EQ(b.clumps[k].orientation.coeffs(), a.clumps[k].orientation.coeffs());
  }
  expect_same_report(b.report, a.report);

  // A file cut short is refused with the reader's name, not read as a bed.
  const std::string cut = w.bytes().substr(0, w.bytes().size() - 3);
  core::ByteReader short_reader(cut, "the cut layer");
  try {
    (void)app::read_ballast_pack(short_reader, lib, density);
    ADD_FAILURE() << "a truncated layer was read";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("the cut layer"), std::string::npos) << e.what();
  }
}

TEST(PackCache, ACribPourComesBackBitForBit) {
  const TemplateLibrary lib = generate_template_library(
      3, SieveGradation::en13450_31_5_50(), ShapeStatistics{}, ClumpGenerationParams{}, 5);
  const double density = 2545.0;
  CribPour a;
  for (const auto& sh : lib.shapes) {
    a.bed.templates.push_back(to_clump_template(sh, density, 0));
    a.bed.template_sieve.push_back(sh.sieve_size);
  }
  a.bed.clumps.push_back({1, {0.7, -0.2, 0.9}, Eigen::Quaterniond(0.5, -0.5, 0.5, 0.5)});
  a.bed.sleeper_centres = {{1.625, 0.3, 1.1}, {1.625, 0.9, 1.1 + 1.0 / 3.0}};
  a.bed.report = distinct_report(1.0);
  a.bed.layer = distinct_report(2.0);  // unlike the report: a swap would show
  a.bed.crib_poured = 17;
  a.bed.crib_porosity = 0.431;
  a.bed.layer_porosity = 0.372;
  a.top = 1.4375;
  a.time_step = 4.9e-6;
  a.crib_sought = 23;
  a.sleeper_volume = 0.0625;

  core::ByteWriter w;
  app::write_crib_pour(w, a);
  w.put<std::uint32_t>(0xC0FFEEu);  // the reader must stop just before it
  core::ByteReader rd(w.bytes(), "the test's crib pour");
  const CribPour b = app::read_crib_pour(rd, lib, density);
  ASSERT_EQ(b.bed.templates.size(), a.bed.templates.size());
  for (std::size_t k = 0; k < a.bed.templates.size(); ++k) {
    EXPECT_EQ(b.bed.templates[k].radii, a.bed.templates[k].radii);
    EXPECT_EQ(b.bed.template_sieve[k], a.bed.template_sieve[k]);
  }
  ASSERT_EQ(b.bed.clumps.size(), 1u);
  EXPECT_EQ(b.bed.clumps[0].template_id, 1);
  EXPECT_EQ(b.bed.clumps[0].position, a.bed.clumps[0].position);
  EXPECT_EQ(b.bed.clumps[0].orientation.coeffs(), a.bed.clumps[0].orientation.coeffs());
  EXPECT_EQ(b.bed.sleeper_centres, a.bed.sleeper_centres);
  expect_same_report(b.bed.report, a.bed.report);
  expect_same_report(b.bed.layer, a.bed.layer);
  EXPECT_EQ(b.bed.crib_poured, a.bed.crib_poured);
  EXPECT_EQ(b.bed.crib_porosity, a.bed.crib_porosity);
  EXPECT_EQ(b.bed.layer_porosity, a.bed.layer_porosity);
  EXPECT_EQ(b.top, a.top);
  EXPECT_EQ(b.time_step, a.time_step);
  EXPECT_EQ(b.crib_sought, a.crib_sought);
  EXPECT_EQ(b.sleeper_volume, a.sleeper_volume);
  EXPECT_EQ(rd.get<std::uint32_t>(), 0xC0FFEEu) << "the reader and the writer disagree";
}
