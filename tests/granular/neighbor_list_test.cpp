// Cell-grid neighbour lists against brute force (DESIGN.md §3.4).
#include "trackbed/granular/neighbor_list.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>

#include "trackbed/granular/engine.hpp"

using namespace trackbed::granular;

namespace {

struct Cloud {
  std::vector<Eigen::Vector3d> x;
  std::vector<double> r;
  std::vector<std::int32_t> clump;
};

// Polydisperse cloud (radii 0.5..1.5 of r0) in [0, 1]^3; pairs of consecutive
// spheres share a clump every third sphere.
Cloud random_cloud(int n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Cloud c;
  std::int32_t id = 0;
  for (int i = 0; i < n; ++i) {
    c.x.emplace_back(u(rng), u(rng), u(rng));
    c.r.push_back(0.02 * (0.5 + u(rng)));
    c.clump.push_back(i % 3 == 1 ? id - 1 : id++);
  }
  return c;
}

std::set<std::pair<std::int32_t, std::int32_t>> listed_within(const NeighborList& nl,
                                                              const Cloud& c, double range) {
  std::set<std::pair<std::int32_t, std::int32_t>> out;
  for (std::size_t i = 0; i + 1 < nl.offsets().size(); ++i)
    for (auto e = nl.offsets()[i]; e < nl.offsets()[i + 1]; ++e) {
      const auto& en = nl.entries()[static_cast<std::size_t>(e)];
      const double d = (c.x[i] - (c.x[static_cast<std::size_t>(en.j)] + nl.shift(en.image))).norm();
      if (d < c.r[i] + c.r[static_cast<std::size_t>(en.j)] + range)
        out.emplace(static_cast<std::int32_t>(i), en.j);
    }
  return out;
}

}  // namespace

TEST(NeighborList, EqualsBruteForceOnPolydisperseCloud) {
  for (bool periodic : {false, true}) {
    const Cloud c = random_cloud(3000, periodic ? 7u : 3u);
    PeriodicBox box;
    if (periodic) box.periodic = {true, true, false};
    const double skin = 0.004;
    NeighborList nl;
    nl.build(c.x, c.r, c.clump, skin, box, 2);
    const auto brute = brute_force_pairs(c.x, c.r, c.clump, skin, box);
    const std::set<std::pair<std::int32_t, std::int32_t>> expect(brute.begin(), brute.end());
    // Every listed pair is within the cut-off (checked with its stored image), none missed.
    EXPECT_EQ(listed_within(nl, c, skin), expect) << "periodic = " << periodic;
    EXPECT_EQ(nl.entries().size(), expect.size());
    EXPECT_GT(expect.size(), 1000u);
    for (const auto& [i, j] : expect)
      EXPECT_NE(c.clump[static_cast<std::size_t>(i)], c.clump[static_cast<std::size_t>(j)]);
  }
}

TEST(NeighborList, IndependentOfThreadCount) {
  const Cloud c = random_cloud(2000, 11u);
  NeighborList a, b;
  a.build(c.x, c.r, c.clump, 0.003, PeriodicBox{}, 1);
  b.build(c.x, c.r, c.clump, 0.003, PeriodicBox{}, 2);
  ASSERT_EQ(a.entries().size(), b.entries().size());
  for (std::size_t k = 0; k < a.entries().size(); ++k) {
    EXPECT_EQ(a.entries()[k].j, b.entries()[k].j);
    EXPECT_EQ(a.entries()[k].image, b.entries()[k].image);
  }
}

TEST(NeighborList, EqualsBruteForceInATwoCellPeriodicBox) {
  // x period 0.14 m with cells of 2 r_max + skin ~ 0.064 m: 2 cells along x, where the
  // stencil meets the other cell through both of its images.
  Cloud c = random_cloud(400, 5u);
  PeriodicBox box;
  box.periodic = {true, false, true};
  box.upper = Eigen::Vector3d(0.14, 1.0, 1.0);
  for (auto& x : c.x) x.x() *= 0.14;
  const double skin = 0.004;
  NeighborList nl;
  nl.build(c.x, c.r, c.clump, skin, box, 1);
  const auto brute = brute_force_pairs(c.x, c.r, c.clump, skin, box);
  const std::set<std::pair<std::int32_t, std::int32_t>> expect(brute.begin(), brute.end());
  EXPECT_EQ(listed_within(nl, c, skin), expect);
  EXPECT_EQ(nl.entries().size(), expect.size());
  EXPECT_GT(expect.size(), 100u);
}

TEST(NeighborList, RejectsTooSmallPeriodicBox) {
  const Cloud c = random_cloud(10, 1u);
  PeriodicBox box;
  box.periodic = {true, false, false};
  box.upper = Eigen::Vector3d(0.05, 1, 1);
  NeighborList nl;
  std::vector<Eigen::Vector3d> x(c.x.size(), Eigen::Vector3d(0.01, 0.5, 0.5));
  EXPECT_THROW(nl.build(x, c.r, c.clump, 0.001, box), std::invalid_argument);
}

// The engine's contacts equal the brute-force overlaps while spheres move through
// many list rebuilds (the half-skin criterion never misses a contact).
TEST(NeighborList, EngineContactsEqualBruteForceWhileMoving) {
  for (bool periodic : {false, true}) {
    EngineSettings s;
    s.gravity.setZero();
    s.threads = 2;
    if (periodic) {
      s.periodic.periodic = {true, true, true};
      s.periodic.lower = Eigen::Vector3d::Zero();
      s.periodic.upper = Eigen::Vector3d::Constant(0.3);
    }
    Engine eng(s);
    Material m;
    m.restitution = 0.9;
    eng.add_material(m);
    std::mt19937_64 rng(periodic ? 5u : 9u);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<int> tpl;
    for (int k = 0; k < 4; ++k)
      tpl.push_back(eng.add_template(ClumpTemplate::sphere(0.006 + 0.002 * k, m.density)));
    for (int i = 0; i < 1500; ++i) {
      ClumpInit init;
      init.position = Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.3;
      init.velocity = Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5) * 2.0;
      eng.add_clump(tpl[static_cast<std::size_t>(i % 4)], init);
    }
    PeriodicBox box = s.periodic;
    std::size_t checked_contacts = 0;
    for (int round = 0; round < 20; ++round) {
      eng.step(25);
      std::set<std::pair<std::int32_t, std::int32_t>> found;
      for (const auto& c : eng.contacts())
        if (c.sphere_b >= 0)
          found.emplace(std::min(c.sphere_a, c.sphere_b), std::max(c.sphere_a, c.sphere_b));
      const auto brute = brute_force_pairs(eng.sphere_positions(), eng.sphere_radii(),
                                           eng.sphere_clumps(), 0.0, box);
      const std::set<std::pair<std::int32_t, std::int32_t>> expect(brute.begin(), brute.end());
      EXPECT_EQ(found, expect) << "round " << round << ", periodic = " << periodic;
      checked_contacts += expect.size();
    }
    EXPECT_GT(eng.neighbor_stats().builds, 5) << "the test must cross several rebuilds";
    EXPECT_GT(checked_contacts, 100u);
  }
}
