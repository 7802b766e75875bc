// Model::gauss_point_volumes (the plastic-zone volume of the track model,
// issue 17): weight x |det J| per Gauss point sums, per block, to the exact
// volume of the reference substructure's trapezoid and box, at both rules.
#include <gtest/gtest.h>

#include <numeric>

#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"

namespace c = trackbed::continuum;

TEST(GaussPointVolumes, SumPerBlockIsTheExactVolume) {
  c::TrackSubstructureSpec spec;  // 4.0 x 0.7 m foundation, 2.5 / 2.0 x 0.3 m embankment
  spec.nx_side = 2;
  spec.nx_embankment = 6;
  spec.ny = 2;
  spec.nz_foundation = 2;
  spec.nz_embankment = 3;
  const double w = spec.slice_width;
  const double foundation = 4.0 * 0.7 * w, embankment = 0.5 * (2.5 + 2.0) * 0.3 * w;
  for (const bool reduced : {false, true}) {
    c::ModelOptions o;
    o.integration = reduced ? c::Integration::Reduced : c::Integration::Full;
    c::Model model(c::make_track_substructure_mesh(spec),
                   {{c::LinearElastic{300e6, 0.3}, 2700.0}, {c::LinearElastic{25e6, 0.3}, 2000.0}},
                   o);
    const auto v = model.gauss_point_volumes();
    ASSERT_EQ(v.size(), model.material_points().size());
    const auto gp = static_cast<std::size_t>(model.gauss_points_per_element());
    double sum[2] = {0.0, 0.0};
    for (std::size_t q = 0; q < v.size(); ++q) {
      EXPECT_GT(v[q], 0.0);
      sum[model.mesh().element_block[q / gp]] += v[q];
    }
    EXPECT_NEAR(sum[0], foundation, 1e-12 * foundation) << (reduced ? "2x2x2" : "3x3x3");
    EXPECT_NEAR(sum[1], embankment, 1e-12 * embankment) << (reduced ? "2x2x2" : "3x3x3");
  }
}
