// SlabPartition: placement by counts, the owner of a point, the halo, and the refusal
// of slabs narrower than the halo (a clump larger than a slab). No MPI needed.
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "trackbed/granular_mpi/slab_partition.hpp"

namespace trackbed::granular_mpi {
namespace {

TEST(SlabPartition, ByCountsSplitsTheCentresEqually) {
  std::vector<Eigen::Vector3d> c;
  for (int i = 0; i < 30; ++i) c.emplace_back(0.01 * ((i * 7) % 30), 0.0, 0.0);  // a shuffle
  const auto p = SlabPartition::by_counts(0, 3, c, 0.05);
  ASSERT_EQ(p.slabs(), 3);
  // Cuts half-way between the 10th and 11th, 20th and 21st centres: 0.095, 0.195 m.
  EXPECT_NEAR(p.cuts()[0], 0.095, 1e-15);
  EXPECT_NEAR(p.cuts()[1], 0.195, 1e-15);
  std::vector<int> count(3, 0);
  for (const auto& x : c) ++count[static_cast<std::size_t>(p.slab_of(x))];
  EXPECT_EQ(count, (std::vector<int>{10, 10, 10}));
  // The halo of slab 1, [0.095, 0.195) m, widened by 0.05 m on both sides.
  EXPECT_TRUE(p.in_halo_of(1, Eigen::Vector3d(0.0451, 0, 0)));
  EXPECT_FALSE(p.in_halo_of(1, Eigen::Vector3d(0.0449, 0, 0)));
  EXPECT_TRUE(p.in_halo_of(1, Eigen::Vector3d(0.2449, 0, 0)));
  EXPECT_FALSE(p.in_halo_of(1, Eigen::Vector3d(0.2451, 0, 0)));
  EXPECT_TRUE(p.in_halo_of(0, Eigen::Vector3d(-1e9, 0, 0)));  // end slabs are open
  EXPECT_TRUE(p.in_halo_of(2, Eigen::Vector3d(1e9, 0, 0)));
}

TEST(SlabPartition, RefusesAClumpLargerThanASlab) {
  // Three slabs over 0.3 m with a 0.2 m halo: the middle one is 0.1 m wide.
  try {
    SlabPartition p(0, {0.1, 0.2}, 0.2);
    FAIL() << "a slab narrower than the halo was accepted";
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("slab 1"), std::string::npos) << msg;
    EXPECT_NE(msg.find("0.1 m wide"), std::string::npos) << msg;
    EXPECT_NE(msg.find("halo 2 r_max + skin = 0.2 m"), std::string::npos) << msg;
    EXPECT_NE(msg.find("use fewer ranks"), std::string::npos) << msg;
  }
  // The same by counts: 30 centres over 0.29 m, 3 ranks, halo 0.2 m.
  std::vector<Eigen::Vector3d> c;
  for (int i = 0; i < 30; ++i) c.emplace_back(0.01 * i, 0.0, 0.0);
  EXPECT_THROW((void)SlabPartition::by_counts(0, 3, c, 0.2), std::invalid_argument);
  EXPECT_NO_THROW((void)SlabPartition::by_counts(0, 3, c, 0.09));           // 0.1 m slabs fit
  EXPECT_NO_THROW((void)SlabPartition::by_counts(0, 2, c, 0.2));            // no interior slab
  EXPECT_THROW(SlabPartition(0, {0.2, 0.1}, 0.05), std::invalid_argument);  // decreasing
  EXPECT_THROW(SlabPartition(3, {0.1}, 0.05), std::invalid_argument);       // axis
}

}  // namespace
}  // namespace trackbed::granular_mpi
