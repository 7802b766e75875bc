// SlabEngine against the serial granular::Engine on the same bed (test_pack.hpp): the
// same contacts and forces on a frozen pack, the same trajectories of a settling pack
// whose clumps cross the cuts, and the state kept exactly across a migration. Run on
// 1, 2 and 3 ranks (tests/CMakeLists.txt); every check compares gathered data.
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "test_pack.hpp"
#include "trackbed/granular_mpi/slab_engine.hpp"

namespace trackbed::granular_mpi {
namespace {

using granular::ClumpMotion;
using granular::Engine;
using granular::EngineSettings;

std::vector<GlobalContact> serial_contacts(const Engine& e) {
  std::vector<GlobalContact> out;
  for (const auto& c : e.contacts())
    out.push_back({c.sphere_a, c.sphere_b, c.boundary, c.point, c.normal, c.force, c.overlap});
  sort_contacts(out);
  return out;
}

EngineSettings one_thread() {
  EngineSettings s;
  s.threads = 1;
  return s;
}

// A frozen pack (at rest, overlapping its neighbours and the walls): the first step's
// force pass sees the initial positions exactly (zero velocity and force: the first
// drift adds 0). Each contact's force is computed from the same numbers in the same
// orientation on every rank, so it must equal the serial one bit for bit; a clump's
// resultant sums them in its rank's neighbour-list order, so it is compared to 1e-12
// of the sum of the magnitudes of its contact forces and weight (a missing or doubled
// contact is off by the whole of one).
TEST(SlabEngine, FrozenPackSameContactsAndForcesAsSerial) {
  test::PackSpec spec;
  spec.spacing = 0.024;
  Engine serial(one_thread());
  test::build_pack(serial, spec);
  SlabEngine dec(MPI_COMM_WORLD, one_thread());
  test::build_pack(dec, spec);
  serial.step(1);
  dec.step(1);
  const auto cs = serial_contacts(serial);
  const auto cd = dec.gather_contacts();
  ASSERT_GT(cs.size(), 500u);
  ASSERT_EQ(cd.size(), cs.size());
  std::size_t mismatched = 0, cross = 0, boundary = 0;
  const auto sphere_clump = serial.sphere_clumps();
  const auto owner = dec.owners();
  for (std::size_t k = 0; k < cs.size(); ++k) {
    const auto& a = cs[k];
    const auto& b = cd[k];
    const bool same = a.sphere_a == b.sphere_a && a.sphere_b == b.sphere_b &&
                      a.boundary == b.boundary && a.force == b.force && a.point == b.point &&
                      a.normal == b.normal && a.overlap == b.overlap;
    if (!same && mismatched++ == 0)
      ADD_FAILURE() << "contact " << k << ": serial (" << a.sphere_a << ", " << a.sphere_b << ", "
                    << a.boundary << ") F = " << a.force.transpose() << ", decomposed ("
                    << b.sphere_a << ", " << b.sphere_b << ", " << b.boundary
                    << ") F = " << b.force.transpose();
    if (a.boundary >= 0) {
      ++boundary;
    } else if (owner[static_cast<std::size_t>(
                   sphere_clump[static_cast<std::size_t>(a.sphere_a)])] !=
               owner[static_cast<std::size_t>(
                   sphere_clump[static_cast<std::size_t>(a.sphere_b)])]) {
      ++cross;
    }
  }
  EXPECT_EQ(mismatched, 0u);
  EXPECT_GT(boundary, 50u);
  if (dec.ranks() > 1) {
    EXPECT_GT(cross, 20u) << "no contact crosses a cut: the test is vacuous";
  }
  // Resultants.
  const auto md = dec.gather_motion();
  std::vector<double> scale(serial.clump_count(), 0.0);
  for (const auto& c : cs) {
    scale[static_cast<std::size_t>(sphere_clump[static_cast<std::size_t>(c.sphere_a)])] +=
        c.force.norm();
    if (c.sphere_b >= 0)
      scale[static_cast<std::size_t>(sphere_clump[static_cast<std::size_t>(c.sphere_b)])] +=
          c.force.norm();
  }
  const double r_bound = 0.0185;  // the 3-sphere clump's bounding radius [m]
  double worst_f = 0.0, worst_t = 0.0;
  std::size_t bitwise = 0;
  for (std::size_t g = 0; g < serial.clump_count(); ++g) {
    const ClumpMotion s = serial.clump_motion(static_cast<int>(g));
    const double w = scale[g] + serial.clump_state(static_cast<int>(g)).mass * 9.81;
    worst_f = std::max(worst_f, (s.force - md[g].force).norm() / w);
    worst_t = std::max(worst_t, (s.torque - md[g].torque).norm() / (w * r_bound));
    bitwise += s.force == md[g].force && s.torque == md[g].torque ? 1 : 0;
  }
  EXPECT_LT(worst_f, 1e-12);
  EXPECT_LT(worst_t, 1e-12);
  if (dec.rank() == 0)
    std::printf(
        "[ frozen   ] %d ranks: %zu contacts (%zu across cuts, %zu on walls), all bit for "
        "bit; resultants: %zu of %zu clumps bit for bit, worst %.2e (force), %.2e "
        "(torque) relative\n",
        dec.ranks(), cs.size(), cross, boundary, bitwise, serial.clump_count(), worst_f, worst_t);
}

// Totals of a state by global id: mass [kg], momentum [kg m/s], angular momentum
// about the origin [kg m^2/s], and sum m |v| (the momentum's scale).
struct Totals {
  double mass = 0.0, scale = 0.0, lscale = 0.0;
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), l = Eigen::Vector3d::Zero();
};
Totals totals(const std::vector<ClumpMotion>& s, const Engine& serial) {
  Totals t;
  for (std::size_t g = 0; g < s.size(); ++g) {
    const double m = serial.clump_state(static_cast<int>(g)).mass;
    t.mass += m;
    t.p += m * s[g].velocity;
    t.l += s[g].position.cross(m * s[g].velocity) + s[g].angular_momentum;
    t.scale += m * s[g].velocity.norm();
    t.lscale += s[g].position.norm() * m * s[g].velocity.norm() + s[g].angular_momentum.norm();
  }
  return t;
}
std::vector<ClumpMotion> serial_motion(const Engine& e) {
  std::vector<ClumpMotion> out;
  for (std::size_t g = 0; g < e.clump_count(); ++g)
    out.push_back(e.clump_motion(static_cast<int>(g)));
  return out;
}

// A pack thrown together (0.5 m/s per component, spins, gravity, walls) for 300 steps
// (60 ms): clumps collide, cross the cuts and migrate. The decomposed run differs from
// the serial one only by the order in which each sphere's contact forces are summed
// (each rank's neighbour lists), i.e. by rounding, which the collisions amplify: after
// 300 steps every centre agrees to 1e-9 m (a clump's radius is 1.85e-2 m; one contact
// missed or counted twice for one step moves its clumps by F dt^2 / m ~ 1e-6 m), every
// velocity to 1e-6 m/s, and the totals to 1e-9 of their scales.
TEST(SlabEngine, SettlingPackFollowsTheSerialRun) {
  test::PackSpec spec;
  spec.speed = 0.5;
  Engine serial(one_thread());
  test::build_pack(serial, spec);
  // A migration skin of 6 mm (3x the neighbour skin): a migration every ~10 steps.
  SlabSettings slabs;
  slabs.migration_skin = 0.006;
  SlabEngine dec(MPI_COMM_WORLD, one_thread(), slabs);
  test::build_pack(dec, spec);
  dec.step(0);  // resolves the time step (as the serial engine does)
  ASSERT_EQ(serial.time_step(), dec.time_step());
  constexpr int kSteps = 300;
  serial.step(kSteps);
  dec.step(kSteps);
  EXPECT_EQ(dec.time(), serial.time());
  const auto md = dec.gather_motion();
  const auto ms = serial_motion(serial);
  double dx = 0.0, dv = 0.0;
  for (std::size_t g = 0; g < ms.size(); ++g) {
    dx = std::max(dx, (md[g].position - ms[g].position).norm());
    dv = std::max(dv, (md[g].velocity - ms[g].velocity).norm());
  }
  EXPECT_LT(dx, 1e-9);
  EXPECT_LT(dv, 1e-6);
  const Totals td = totals(md, serial), ts = totals(ms, serial);
  EXPECT_EQ(td.mass, ts.mass);  // summed in the same (global) order
  EXPECT_LT((td.p - ts.p).norm(), 1e-9 * ts.scale);
  EXPECT_LT((td.l - ts.l).norm(), 1e-9 * ts.lscale);
  EXPECT_GT(dec.migrations(), 3);
  if (dec.ranks() > 1) {
    EXPECT_GT(dec.clumps_moved(), 0) << "no clump crossed a cut";
  }
  // Each clump is owned by exactly one rank.
  long long owned = static_cast<long long>(dec.owned_count()), all = 0;
  MPI_Allreduce(&owned, &all, 1, MPI_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
  EXPECT_EQ(all, static_cast<long long>(ms.size()));
  if (dec.rank() == 0)
    std::printf(
        "[ settling ] %d ranks, %d steps: %lld migrations, %lld clumps changed rank; max "
        "|dx| = %.2e m, |dv| = %.2e m/s; momentum off by %.2e, angular momentum by "
        "%.2e (relative to their scales)\n",
        dec.ranks(), kSteps, static_cast<long long>(dec.migrations()),
        static_cast<long long>(dec.clumps_moved()), dx, dv, (td.p - ts.p).norm() / ts.scale,
        (td.l - ts.l).norm() / ts.lscale);
}

// A migration moves every clump's exact state (so mass, momentum and angular momentum
// are kept bit for bit) and the contact histories with it: the run continues exactly
// as one whose engines were not rebuilt, up to the summation order (as above).
TEST(SlabEngine, MigrationKeepsTheStateExactly) {
  test::PackSpec spec;
  spec.speed = 0.5;
  SlabEngine dec(MPI_COMM_WORLD, one_thread());
  test::build_pack(dec, spec);
  dec.step(60);
  const auto before = dec.gather_motion();
  dec.migrate();
  const auto after = dec.gather_motion();
  ASSERT_EQ(before.size(), after.size());
  std::size_t differ = 0;
  for (std::size_t g = 0; g < before.size(); ++g) {
    const auto& a = before[g];
    const auto& b = after[g];
    differ += a.position == b.position && a.orientation.coeffs() == b.orientation.coeffs() &&
                      a.velocity == b.velocity && a.angular_momentum == b.angular_momentum &&
                      a.angular_velocity == b.angular_velocity && a.force == b.force &&
                      a.torque == b.torque
                  ? 0
                  : 1;
  }
  EXPECT_EQ(differ, 0u);
  // The histories went along: a second run, identical up to step 60 but not migrated
  // there, computes step 61 from the same positions and velocities (step 60's
  // resultants were summed before the migration), so every contact force of step 61
  // must be the same bit for bit; a history lost in the move would restart its shear
  // spring at zero.
  SlabEngine ref(MPI_COMM_WORLD, one_thread());
  test::build_pack(ref, spec);
  ref.step(60);
  ref.step(1);
  dec.step(1);
  const auto cr = ref.gather_contacts(), cd = dec.gather_contacts();
  ASSERT_EQ(cr.size(), cd.size());
  double worst = 0.0;
  for (std::size_t k = 0; k < cr.size(); ++k) {
    EXPECT_EQ(cr[k].sphere_a, cd[k].sphere_a);
    EXPECT_EQ(cr[k].sphere_b, cd[k].sphere_b);
    worst = std::max(worst, (cr[k].force - cd[k].force).norm());
  }
  EXPECT_EQ(worst, 0.0);
  EXPECT_GT(cr.size(), 300u);
}

// The engine refuses cuts that leave an interior slab narrower than the halo (2 r_max +
// skin = 2 x 18.5 mm + about 1.8 mm here: a clump larger than a slab), and a wrong
// number of cuts, on every rank alike (before any collective call).
TEST(SlabEngine, RefusesASlabNarrowerThanTheHalo) {
  int ranks = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  SlabSettings wrong_count;
  wrong_count.cuts.assign(static_cast<std::size_t>(ranks), 0.1);  // ranks cuts, not ranks - 1
  SlabEngine a(MPI_COMM_WORLD, one_thread(), wrong_count);
  test::build_pack(a, test::PackSpec{});
  EXPECT_THROW(a.step(1), std::invalid_argument);
  if (ranks >= 3) {
    SlabSettings narrow;
    for (int r = 1; r < ranks; ++r) narrow.cuts.push_back(0.1 + 0.03 * (r - 1));  // 30 mm slabs
    SlabEngine b(MPI_COMM_WORLD, one_thread(), narrow);
    test::build_pack(b, test::PackSpec{});
    try {
      b.step(1);
      ADD_FAILURE() << "a 30 mm slab was accepted with a halo of about 39 mm";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("less than the halo"), std::string::npos) << e.what();
    }
  }
}
}  // namespace
}  // namespace trackbed::granular_mpi
