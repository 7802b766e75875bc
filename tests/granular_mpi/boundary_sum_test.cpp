// Boundaries over ranks: a wall's reaction summed over the ranks counts each contact
// once (a ghost's contact is its owner's) and equals the serial one up to the summation
// order; a free rigid body (a box with a spring-dashpot load, as the sleeper on its rail
// pad) resting on a pack that spans the cuts is integrated from that sum identically on
// every rank and moves as in the serial engine. Run on 1, 2 and 3 ranks.
#include <gtest/gtest.h>
#include <mpi.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <set>
#include <vector>

#include "test_pack.hpp"
#include "trackbed/granular_mpi/slab_engine.hpp"

namespace trackbed::granular_mpi {
namespace {

using granular::Engine;
using granular::EngineSettings;

EngineSettings one_thread() {
  EngineSettings s;
  s.threads = 1;
  return s;
}

// Whether `v` (the same count on every rank) has the same bits on every rank.
bool same_on_every_rank(const std::vector<double>& v) {
  int ranks = 1;
  MPI_Comm_size(MPI_COMM_WORLD, &ranks);
  std::vector<double> all(v.size() * static_cast<std::size_t>(ranks));
  MPI_Allgather(v.data(), static_cast<int>(v.size()), MPI_DOUBLE, all.data(),
                static_cast<int>(v.size()), MPI_DOUBLE, MPI_COMM_WORLD);
  for (std::size_t k = 0; k < all.size(); ++k)
    if (std::memcmp(&all[k], &v[k % v.size()], sizeof(double)) != 0) return false;
  return true;
}

// Per boundary of a serial engine's last force pass: the sum of |F| of its contacts [N]
// and of |x| |F| [N m] (the scales of its force and moment).
std::vector<std::array<double, 2>> reaction_scales(const Engine& e) {
  std::vector<std::array<double, 2>> s(e.boundary_count(), {0.0, 0.0});
  for (const auto& c : e.contacts())
    if (c.boundary >= 0) {
      s[static_cast<std::size_t>(c.boundary)][0] += c.force.norm();
      s[static_cast<std::size_t>(c.boundary)][1] += c.point.norm() * c.force.norm();
    }
  return s;
}

// The five plane walls' reactions, decomposed against serial, relative to their scales;
// also whether the caller's walls report the sums (force()), the same on every rank.
struct WallComparison {
  double force = 0.0, moment = 0.0;  // worst relative difference [-]
  bool callers_walls_report_sums = true;
  bool same_on_every_rank = true;
  double smallest_scale = 0.0;  // [N]
};
WallComparison compare_walls(const Engine& serial, const SlabEngine& dec) {
  WallComparison w;
  const auto scale = reaction_scales(serial);
  w.smallest_scale = 1e300;
  std::vector<double> bits;
  for (int b = 0; b < static_cast<int>(serial.boundary_count()); ++b) {
    const auto bb = static_cast<std::size_t>(b);
    const Eigen::Vector3d fs = serial.boundary(b).force(), ms = serial.boundary(b).moment();
    const Eigen::Vector3d fd = dec.boundary_force(b), md = dec.boundary_moment(b);
    w.force = std::max(w.force, (fs - fd).norm() / scale[bb][0]);
    w.moment = std::max(w.moment, (ms - md).norm() / scale[bb][1]);
    w.smallest_scale = std::min(w.smallest_scale, scale[bb][0]);
    w.callers_walls_report_sums = w.callers_walls_report_sums && dec.boundary(b).force() == fd &&
                                  dec.boundary(b).moment() == md;
    for (int k = 0; k < 3; ++k) {
      bits.push_back(fd[k]);
      bits.push_back(md[k]);
    }
  }
  w.same_on_every_rank = same_on_every_rank(bits);
  return w;
}

// The frozen pack (tests/granular_mpi/slab_engine_test.cpp): every contact is the serial
// one bit for bit, so a wall's summed reaction differs from the serial one only by the
// order of its additions: 1e-13 of the sum of its contacts' |F| (a ghost's contact
// counted as well, or a rank's share missing, is off by a whole contact force: more than
// 1e-2 of that sum here, since no wall has 100 contacts).
TEST(BoundarySum, PlaneWallReactionsOfAFrozenPackEqualTheSerialOnes) {
  test::PackSpec spec;
  spec.spacing = 0.024;
  Engine serial(one_thread());
  test::build_pack(serial, spec);
  SlabEngine dec(MPI_COMM_WORLD, one_thread());
  test::build_pack(dec, spec);
  serial.step(1);
  dec.step(1);
  const WallComparison w = compare_walls(serial, dec);
  EXPECT_LT(w.force, 1e-13);
  EXPECT_LT(w.moment, 1e-13);
  EXPECT_TRUE(w.callers_walls_report_sums);
  EXPECT_TRUE(w.same_on_every_rank);
  EXPECT_GT(w.smallest_scale, 0.0);
  if (dec.rank() == 0)
    std::printf(
        "[ walls    ] %d ranks, frozen: reactions off by %.2e (force), %.2e (moment) "
        "relative\n",
        dec.ranks(), w.force, w.moment);
}

// The settling pack of slab_engine_test.cpp after 300 steps: the trajectories agree to
// ~1e-14 m there, so each contact force to ~k 1e-14 m (k ~ 1e3-1e4 N/m): the walls'
// reactions to 1e-8 of their scales (a whole contact missed or doubled: > 1e-2).
TEST(BoundarySum, PlaneWallReactionsOfASettlingPackFollowTheSerialRun) {
  test::PackSpec spec;
  spec.speed = 0.5;
  Engine serial(one_thread());
  test::build_pack(serial, spec);
  SlabSettings slabs;
  slabs.migration_skin = 0.006;
  SlabEngine dec(MPI_COMM_WORLD, one_thread(), slabs);
  test::build_pack(dec, spec);
  serial.step(300);
  dec.step(300);
  const WallComparison w = compare_walls(serial, dec);
  EXPECT_LT(w.force, 1e-8);
  EXPECT_LT(w.moment, 1e-8);
  EXPECT_TRUE(w.callers_walls_report_sums);
  EXPECT_TRUE(w.same_on_every_rank);
  if (dec.rank() == 0)
    std::printf(
        "[ walls    ] %d ranks, 300 settling steps: reactions off by %.2e (force), "
        "%.2e (moment) relative\n",
        dec.ranks(), w.force, w.moment);
}

// A boundary that keeps a per-sphere state (as FeSurfaceBoundary keeps its warm starts):
// each sphere's centre at the last narrow phase, moved along by renumber_spheres. It
// touches nothing. A state that does not follow its sphere shows as a remembered centre
// far from the sphere's centre now.
class CentreKeeper final : public granular::Boundary {
 public:
  // Farther than a step moves a sphere here (under 1.5 mm), nearer than any two
  // spheres' centres (12 mm within a clump).
  static constexpr double kStray = 0.005;  // [m]
  std::string name() const override { return "centre keeper"; }
  int material() const override { return 0; }
  void begin_step(double, double) override {}
  void find_contacts(const granular::SphereView& s, double,
                     std::vector<granular::BoundaryContact>&) override {
    for (std::size_t i = 0; i < s.position.size() && i < kept.size(); ++i)
      if (known[i] && (s.position[i] - kept[i]).norm() > kStray) ++strays;
    kept.assign(s.position.begin(), s.position.end());
    known.assign(kept.size(), 1);
  }
  void apply_contact_forces(std::span<const granular::BoundaryContact>,
                            std::span<const Eigen::Vector3d>) override {}
  void end_step(double, double) override {}
  Eigen::Vector3d force() const override { return Eigen::Vector3d::Zero(); }
  Eigen::Vector3d moment() const override { return Eigen::Vector3d::Zero(); }
  void renumber_spheres(std::span<const std::int32_t> old_index) override {
    std::vector<Eigen::Vector3d> moved(old_index.size(), Eigen::Vector3d::Zero());
    std::vector<std::uint8_t> moved_known(old_index.size(), 0);
    for (std::size_t i = 0; i < old_index.size(); ++i) {
      const std::int32_t o = old_index[i];
      if (o >= 0 && static_cast<std::size_t>(o) < kept.size()) {
        moved[i] = kept[static_cast<std::size_t>(o)];
        moved_known[i] = known[static_cast<std::size_t>(o)];
      }
      if (o != static_cast<std::int32_t>(i)) ++shifted;
    }
    kept = std::move(moved);
    known = std::move(moved_known);
    ++renumbers;
  }
  std::vector<Eigen::Vector3d> kept;
  std::vector<std::uint8_t> known;
  long strays = 0, renumbers = 0, shifted = 0;
};

// A rank's engine rebuilt at a migration renumbers its spheres; the boundaries' per-sphere
// states follow their spheres (SlabEngine calls Boundary::renumber_spheres with the
// old numbers): over 300 steps of a settling pack, with migrations that shift the local
// numbering, no kept centre strays from its sphere. (Without the call, every sphere
// after the first one that leaves or enters a rank would take another's state.)
TEST(BoundarySum, PerSphereStatesFollowTheirSpheresThroughMigrations) {
  test::PackSpec spec;
  spec.speed = 0.5;
  SlabSettings slabs;
  slabs.migration_skin = 0.006;
  SlabEngine dec(MPI_COMM_WORLD, one_thread(), slabs);
  test::build_pack(dec, spec);
  auto keeper = std::make_shared<CentreKeeper>();
  dec.add_boundary(keeper);
  dec.step(300);
  EXPECT_EQ(keeper->strays, 0);
  EXPECT_GT(keeper->renumbers, 0);
  long shifted = keeper->shifted, all_shifted = 0;
  MPI_Allreduce(&shifted, &all_shifted, 1, MPI_LONG, MPI_SUM, MPI_COMM_WORLD);
  if (dec.ranks() > 1) {
    EXPECT_GT(all_shifted, 0) << "no migration renumbered a sphere: the test is vacuous";
  }
  if (dec.rank() == 0)
    std::printf("[ renumber ] %d ranks: %lld migrations, %ld renumbered spheres (all ranks)\n",
                dec.ranks(), static_cast<long long>(dec.migrations()), all_shifted);
}

// A pack of 15 x 4 x 3 clumps settled under gravity (serially, with local damping, for
// 1500 steps: 0.3 s), as the starting state of the free-box runs.
struct SettledPack {
  test::PackSpec spec;
  std::vector<granular::ClumpInit> clumps;
  double top = 0.0;  // the highest sphere top [m]
};
SettledPack settled_pack() {
  SettledPack s;
  s.spec.nx = 12;
  s.spec.nz = 3;
  s.spec.spacing = 0.04;  // no initial overlaps (bounding diameter 37 mm): a quiet pour
  EngineSettings settings = one_thread();
  settings.local_damping = 0.3;
  Engine e(settings);
  test::build_pack(e, s.spec);
  e.step(2500);
  for (std::size_t c = 0; c < e.clump_count(); ++c) {
    const auto m = e.clump_motion(static_cast<int>(c));
    s.clumps.push_back({m.position, m.orientation, m.velocity, m.angular_velocity});
  }
  for (std::size_t i = 0; i < e.sphere_count(); ++i)
    s.top = std::max(s.top, e.sphere_positions()[i].z() + e.sphere_radii()[i]);
  return s;
}

// A free box (6 kg, rotation free) let down 1 mm above that pack, over all of it (its
// edges outside the pack: a sphere at an edge may switch facets, and so lose its contact
// history, on a rounding-level difference), held down off-centre by a spring-dashpot
// (the sleeper's rail pad: 30 N at the start), 400 steps (78 ms: it lands on a dozen
// stones across the cuts, beds in and rocks).
struct BoxSpec {
  Eigen::Vector3d half = Eigen::Vector3d(0.25, 0.09, 0.01);  // half extents [m]
  double mass = 6.0;                                         // [kg]
};
template <class E>
std::shared_ptr<granular::RigidWall> add_box(E& eng, const SettledPack& s, const BoxSpec& b) {
  const test::PackSpec& p = s.spec;
  granular::TriangleMesh mesh;
  mesh.add_box(-b.half, b.half);
  granular::RigidPose pose;
  pose.position =
      Eigen::Vector3d(0.5 * p.spacing * p.nx, 0.5 * p.spacing * p.ny, s.top + 0.001 + b.half.z());
  auto box = std::make_shared<granular::RigidWall>("box", mesh, 0, pose);
  const Eigen::Vector3d e = 2.0 * b.half;
  box->set_free(b.mass,
                b.mass / 12.0 *
                    Eigen::Vector3d(e.y() * e.y() + e.z() * e.z(), e.x() * e.x() + e.z() * e.z(),
                                    e.x() * e.x() + e.y() * e.y()),
                Eigen::Vector3d(0, 0, -9.81));
  granular::SpringDashpotLoad pad;
  pad.point_body = Eigen::Vector3d(0.12, 0.01, b.half.z());
  pad.stiffness = 1e4;                                  // [N/m]
  pad.damping = 5.0;                                    // [N s/m]
  pad.anchor = pose.position.z() + b.half.z() - 0.003;  // pulls down by 30 N
  box->add_spring_dashpot(pad);
  eng.add_boundary(box);
  return box;
}

std::vector<double> pose_bits(const granular::RigidWall& w) {
  const auto& p = w.pose();
  std::vector<double> v;
  for (int k = 0; k < 3; ++k) v.push_back(p.position[k]);
  for (int k = 0; k < 4; ++k) v.push_back(p.orientation.coeffs()[k]);
  for (int k = 0; k < 3; ++k) v.push_back(p.velocity[k]);
  for (int k = 0; k < 3; ++k) v.push_back(p.angular_velocity[k]);
  for (int k = 0; k < 3; ++k) v.push_back(w.force()[k]);
  v.push_back(w.spring_dashpot_force(0));
  return v;
}

// The box's pose follows the serial run to rounding: the decomposed run differs only by
// the order of the additions of contact forces (each sphere's, and the box's reaction:
// its ranks' shares); after 400 steps its centre agrees to 1e-9 m, its orientation to
// 1e-9, its velocities to 1e-6 m/s and 1e-5 rad/s (measured: ~1e-16, 1e-16, 1e-15 and
// 1e-14; with the ghosts' contacts counted as well the box is 5e-5 m off, with each rank
// moving its box by its own share 2e-3 m). And every rank holds the same pose, bit for bit.
TEST(BoundarySum, FreeBoxOnAPackAcrossTheCutsMovesAsInTheSerialEngine) {
  const SettledPack pack = settled_pack();
  const BoxSpec bs;
  Engine serial(one_thread());
  test::build_pack(serial, pack.spec, pack.clumps);
  const auto box_s = add_box(serial, pack, bs);
  SlabSettings slabs;
  slabs.migration_skin = 0.006;
  SlabEngine dec(MPI_COMM_WORLD, one_thread(), slabs);
  test::build_pack(dec, pack.spec, pack.clumps);
  const auto box_d = add_box(dec, pack, bs);
  const int box = static_cast<int>(dec.boundary_count()) - 1;
  const double z0 = box_s->pose().position.z();
  constexpr int kSteps = 400;
  double worst_x = 0.0, worst_q = 0.0, worst_v = 0.0, worst_w = 0.0;
  bool same = true;
  std::set<int> ranks_touching;
  std::size_t ghosted = 0;  // box contacts (per 20 steps) of clumps that are ghosts elsewhere
  for (int block = 0; block < kSteps / 20; ++block) {
    serial.step(20);
    dec.step(20);
    const auto& ps = box_s->pose();
    const auto& pd = box_d->pose();
    worst_x = std::max(worst_x, (ps.position - pd.position).norm());
    worst_q = std::max(worst_q, (ps.orientation.coeffs() - pd.orientation.coeffs()).norm());
    worst_v = std::max(worst_v, (ps.velocity - pd.velocity).norm());
    worst_w = std::max(worst_w, (ps.angular_velocity - pd.angular_velocity).norm());
    same = same_on_every_rank(pose_bits(*box_d)) && same;
    const auto owner = dec.owners();
    const auto sphere_clump = serial.sphere_clumps();
    const auto motion = dec.gather_motion();
    for (const auto& c : dec.gather_contacts()) {
      if (c.boundary != box) continue;
      const auto g = static_cast<std::size_t>(sphere_clump[static_cast<std::size_t>(c.sphere_a)]);
      ranks_touching.insert(owner[g]);
      for (int q = 0; q < dec.ranks(); ++q)
        if (q != owner[g] && dec.partition().in_halo_of(q, motion[g].position)) ++ghosted;
    }
  }
  EXPECT_TRUE(same) << "the ranks' boxes differ";
  EXPECT_LT(worst_x, 1e-9);
  EXPECT_LT(worst_q, 1e-9);
  EXPECT_LT(worst_v, 1e-6);
  EXPECT_LT(worst_w, 1e-5);
  // Not vacuous: the box landed (its reaction carries it) and rests on every rank's spheres.
  const double drop = z0 - box_s->pose().position.z();
  EXPECT_GT(drop, 0.001);
  EXPECT_GT(box_s->force().z(), 1.0);
  EXPECT_EQ(static_cast<int>(ranks_touching.size()), dec.ranks());
  EXPECT_NE(box_s->pose().angular_velocity.norm(), 0.0);
  if (dec.ranks() > 1) {
    EXPECT_GT(ghosted, 0u) << "no box contact of a ghosted clump: counting ghosts is not tested";
  }
  if (dec.rank() == 0)
    std::printf(
        "[ free box ] %d ranks, %d steps: dropped %.2f mm, reaction %.2f N, on %zu "
        "ranks' spheres (%zu samples of ghosted ones); max |dx| = %.2e m, |dq| = %.2e, |dv| = %.2e "
        "m/s, |dw| = %.2e "
        "rad/s; the ranks' poses %s\n",
        dec.ranks(), kSteps, 1e3 * drop, box_s->force().z(), ranks_touching.size(), ghosted,
        worst_x, worst_q, worst_v, worst_w, same ? "bit for bit equal" : "DIFFER");
}

}  // namespace
}  // namespace trackbed::granular_mpi
