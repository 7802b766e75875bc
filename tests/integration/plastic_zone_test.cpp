// The plastic zone (trackbed/app/plastic_zone.hpp) of a block whose Gauss
// points are given known equivalent plastic strains, against the closed form
// of its element volumes and the 3-point Gauss abscissae.
#include "trackbed/app/plastic_zone.hpp"

#include <gtest/gtest.h>
#include <trackbed/continuum/linear_elastic.hpp>
#include <trackbed/continuum/mesh_generator.hpp>

#include <cmath>

using namespace trackbed;

TEST(PlasticZone, CountsTheTopLayerAboveTheThresholdAndEveryYieldedPointApart) {
  // A 2 m x 1 m x 2 m block of 2 x 1 x 2 unit hex20 elements, one block.
  continuum::BoxMeshSpec spec;
  spec.lengths = {2.0, 1.0, 2.0};
  spec.nx = 2;
  spec.nz = 2;
  continuum::Model model(continuum::make_box_mesh(spec),
                         {continuum::Region{continuum::LinearElastic{1e7, 0.3}, 1800.0}});
  const std::vector<Eigen::Vector3d> xyz = model.gauss_point_positions();
  const std::vector<double> volume = model.gauss_point_volumes();
  // Upper layer (z > 1 m) above the threshold 1e-3; the lower layer's x < 1 m
  // element yielded below it; the x > 1 m element never yielded.
  auto& pts = model.material_points_mutable();
  for (std::size_t q = 0; q < pts.size(); ++q) {
    pts[q].eq_plastic_strain = xyz[q].z() > 1.0 ? 2e-3 : (xyz[q].x() < 1.0 ? 5e-4 : 0.0);
  }
  const app::PlasticZone z = app::plastic_zone(model, volume, xyz, 1e-3, 2.0);
  EXPECT_NEAR(z.volume, 2.0, 1e-12);          // the upper layer: 2 x 1 x 1 m^3
  EXPECT_NEAR(z.yielded_volume, 3.0, 1e-12);  // and the yielded lower element
  // The upper layer's lowest Gauss points sit at zeta = -sqrt(3/5) of an
  // element spanning z = 1..2 m: depth 2 - (1.5 - 0.5 sqrt(3/5)) m.
  EXPECT_NEAR(z.depth, 0.5 * (1.0 + std::sqrt(0.6)), 1e-12);
  // Block 0 is the whole block; no element belongs to block 1.
  const app::PlasticZone b0 = app::plastic_zone(model, volume, xyz, 1e-3, 2.0, 0);
  EXPECT_EQ(b0.volume, z.volume);
  EXPECT_EQ(b0.yielded_volume, z.yielded_volume);
  EXPECT_EQ(b0.depth, z.depth);
  const app::PlasticZone b1 = app::plastic_zone(model, volume, xyz, 1e-3, 2.0, 1);
  EXPECT_EQ(b1.volume, 0.0);
  EXPECT_EQ(b1.yielded_volume, 0.0);
  EXPECT_EQ(b1.depth, 0.0);
}
