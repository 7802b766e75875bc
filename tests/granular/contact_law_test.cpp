// The engine's contact law against the reference law of contact_model.hpp
// (contact_force, the per-pair Eigen form), contact by contact, on every build. The
// one-material pair loop runs the packed law where the build has AVX2 or AVX-512
// (engine_forces.cpp, kPackedContactLaw: structure-of-arrays batches, its own geometry and
// contact-point velocity algebra); two materials send every pair through the
// per-pair kernel. Without AVX2 both runs take the per-pair path, so comparing the
// two runs with each other (PackedContactLaw in engine_test.cpp) would compare that
// path with itself; here each run is compared with the reference computed from the
// state alone (positions, velocities, spins, radii, masses, the materials' mixing
// and calibration), with the tangential histories carried by the test.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include "trackbed/granular/contact_model.hpp"
#include "trackbed/granular/engine.hpp"
#include "trackbed/granular/material.hpp"

using namespace trackbed::granular;

namespace {

struct Comparison {
  std::size_t contacts = 0;               ///< contacts of the last pass
  std::size_t sliding = 0, sticking = 0;  ///< contact-passes at |Ft| = mu Fn, below it
  double max_force = 0.0, max_force_error = 0.0, max_geometry_error = 0.0;
};

/// 216 spheres on a jittered lattice overlapping by about 0.5 % of the radius, with
/// random velocities and spins, the default contact model (Hertz, viscoelastic
/// damping calibrated at first touch, Coulomb history), no gravity, no walls. The
/// state is held and the force pass evaluated `passes` times: each pass advances the
/// tangential springs by v_t dt, so that the later passes have grown springs, rotated
/// into the tangent plane, and many contacts slide.
Comparison compare_with_reference(bool two_materials, int passes) {
  EngineSettings es;
  es.gravity.setZero();
  Engine eng(es);
  Material m;  // the defaults: E = 5 GPa, nu = 0.22, mu = 0.5, e = 0.5
  eng.add_material(m);
  if (two_materials) eng.add_material(m);
  const double r = 0.01, pitch = 1.99 * r;
  const int tid = eng.add_template(ClumpTemplate::sphere(r, m.density, 0));
  const int tid2 = two_materials ? eng.add_template(ClumpTemplate::sphere(r, m.density, 1)) : tid;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int k = 0;
  for (int iz = 0; iz < 6; ++iz)
    for (int iy = 0; iy < 6; ++iy)
      for (int ix = 0; ix < 6; ++ix, ++k) {
        ClumpInit init;
        init.position = Eigen::Vector3d(ix * pitch, iy * pitch, iz * pitch) +
                        0.003 * r * Eigen::Vector3d(u(rng), u(rng), u(rng));
        init.velocity = 0.5 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        init.angular_velocity = 50.0 * Eigen::Vector3d(u(rng), u(rng), u(rng));
        eng.add_clump(k % 2 ? tid2 : tid, init);
      }
  const double dt = eng.time_step();

  // The reference's constants, from the materials as Engine::prepare documents them.
  const PairMaterial pm = mix(m, m);
  PairConstants pc;
  pc.normal.effective_modulus = pm.effective_modulus;
  pc.tangential.effective_shear = pm.effective_shear;
  pc.tangential.friction = pm.friction;
  pc.damping.damping_time = pm.damping_time;
  pc.damping.reference_impact_speed = es.contact.reference_impact_speed;
  pc.damping.hertz_damping_number = hertz_damping_number(pm.restitution);

  std::map<std::pair<int, int>, ContactHistory> history;
  Comparison out;
  for (int pass = 0; pass < passes; ++pass) {
    eng.evaluate_contact_forces();
    const auto x = eng.sphere_positions();
    const auto v = eng.sphere_velocities();
    const auto rad = eng.sphere_radii();
    const auto clump = eng.sphere_clumps();
    const std::vector<ContactRecord> records = eng.contacts();
    // Every touching pair is a contact (brute force), and nothing else is.
    std::size_t touching = 0;
    for (std::size_t a = 0; a < x.size(); ++a)
      for (std::size_t b = a + 1; b < x.size(); ++b)
        touching += (x[a] - x[b]).norm() < rad[a] + rad[b];
    EXPECT_EQ(records.size(), touching) << "pass " << pass;
    out.contacts = records.size();
    for (const ContactRecord& c : records) {
      EXPECT_GE(c.sphere_b, 0);  // no walls
      const int a = c.sphere_a, b = c.sphere_b;
      const ClumpState sa = eng.clump_state(clump[a]), sb = eng.clump_state(clump[b]);
      const Eigen::Vector3d dx = x[a] - x[b];
      const double dist = dx.norm();
      ContactGeometry g;
      g.normal = dx / dist;
      g.overlap = rad[a] + rad[b] - dist;
      const Eigen::Vector3d arm_a = -(rad[a] - 0.5 * g.overlap) * g.normal;
      const Eigen::Vector3d arm_b = (rad[b] - 0.5 * g.overlap) * g.normal;
      g.velocity =
          (v[a] + sa.angular_velocity.cross(arm_a)) - (v[b] + sb.angular_velocity.cross(arm_b));
      g.effective_radius = effective_radius(rad[a], rad[b]);
      g.sqrt_effective_radius = std::sqrt(g.effective_radius);
      g.effective_mass = effective_mass(sa.mass, sb.mass);
      ContactHistory& h = history[{a, b}];
      const ContactForce ref =
          contact_force<HertzNormal, ViscoelasticDamping, CoulombHistoryTangential>(pc, g, h, dt);
      out.max_force = std::max(out.max_force, ref.force.norm());
      out.max_force_error = std::max(out.max_force_error, (c.force - ref.force).norm());
      out.max_geometry_error = std::max({out.max_geometry_error, (c.normal - g.normal).norm(),
                                         std::abs(c.overlap - g.overlap) / g.overlap});
      const Eigen::Vector3d ft = ref.force - ref.normal_force * g.normal;
      const bool slides = ft.norm() > (1 - 1e-9) * pc.tangential.friction * ref.normal_force;
      out.sliding += slides;
      out.sticking += !slides && ft.norm() > 0.0;
    }
  }
  return out;
}

}  // namespace

// Tolerance: the engine's law and the reference are the same arithmetic (the packed
// loop is contact_force_plain over arrays, without fused multiply-adds:
// -ffp-contract=off), so they agree to rounding: 1e-12 of the largest force
// (measured: 3e-13 N and 1e-13 N of 601 N). A
// wrong lever arm (r instead of r - xn/2) is off by 4.4 N (measured); a spring not
// kept or not capped, or a damping time not kept from first touch, by far more.
TEST(ContactLaw, OneMaterialPairLoopEqualsTheReferenceLaw) {
  const Comparison c = compare_with_reference(false, 40);
  std::printf(
      "one material: %zu contacts; over the passes %zu sliding, %zu sticking; force "
      "error %.2e of %.3g N\n",
      c.contacts, c.sliding, c.sticking, c.max_force_error, c.max_force);
  EXPECT_GT(c.contacts, 300u);
  EXPECT_GT(c.sliding, 1000u);   // the slip branch is exercised ...
  EXPECT_GT(c.sticking, 1000u);  // ... and so is the growing spring
  EXPECT_LT(c.max_geometry_error, 1e-12);
  EXPECT_LT(c.max_force_error, 1e-12 * c.max_force);
}

TEST(ContactLaw, PerPairKernelEqualsTheReferenceLaw) {
  const Comparison c = compare_with_reference(true, 40);
  std::printf(
      "two materials: %zu contacts; over the passes %zu sliding, %zu sticking; force "
      "error %.2e of %.3g N\n",
      c.contacts, c.sliding, c.sticking, c.max_force_error, c.max_force);
  EXPECT_GT(c.contacts, 300u);
  EXPECT_GT(c.sliding, 1000u);
  EXPECT_GT(c.sticking, 1000u);
  EXPECT_LT(c.max_geometry_error, 1e-12);
  EXPECT_LT(c.max_force_error, 1e-12 * c.max_force);
}
