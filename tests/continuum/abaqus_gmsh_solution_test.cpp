// Imported meshes give the same FE solution as the generated mesh of the same
// block (issue 4: "an imported .inp and the generated mesh of the same block
// give the same displacements"), for .inp (our export, re-read) and for a
// .msh written by Gmsh itself (different node numbering and order).
#include "trackbed/continuum/abaqus.hpp"
#include "trackbed/continuum/gmsh.hpp"
#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"
#include "trackbed/continuum/static_solver.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <sstream>
#include <string>

namespace tc = trackbed::continuum;

namespace {

// Linear static solution of a mesh: node set `fixed` clamped, a uniform
// traction (shear and normal, so that all three components respond) on face
// set `loaded`.
Eigen::VectorXd clamped_solution(const tc::Mesh& mesh, const std::string& fixed,
                                 const std::string& loaded) {
  std::vector<tc::Region> regions(mesh.block_names.size(),
                                  tc::Region{tc::LinearElastic{2.0e7, 0.3}, 2000.0});
  tc::Model model(mesh, regions);
  model.fix_node_set(fixed, {true, true, true});
  Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
  model.add_face_traction(model.face_set(loaded), Eigen::Vector3d(3e3, -1e3, -5e4), f);
  return tc::solve_linear_static(model, f);
}

}  // namespace

TEST(AbaqusImportSolution, ReimportedTrackMeshGivesIdenticalDisplacements) {
  tc::TrackSubstructureSpec spec;
  spec.nx_side = 1;
  spec.nx_embankment = 4;
  spec.ny = 2;
  spec.nz_foundation = 2;
  spec.nz_embankment = 2;
  const tc::Mesh generated = tc::make_track_substructure_mesh(spec);
  std::stringstream deck;
  tc::write_abaqus_inp(generated, deck);
  const tc::Mesh imported = tc::parse_abaqus_inp(deck, "track.inp");
  const Eigen::VectorXd a = clamped_solution(generated, "bottom", "embankment_top");
  const Eigen::VectorXd b = clamped_solution(imported, "bottom", "embankment_top");
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GT(a.lpNorm<Eigen::Infinity>(), 1e-4);  // a real deflection [m]
  // Same nodes, order and elements: the same arithmetic.
  EXPECT_EQ((a - b).lpNorm<Eigen::Infinity>(), 0.0);
}

TEST(GmshImportSolution, GmshBoxGivesTheGeneratedBoxDisplacements) {
  const tc::Mesh gm =
      tc::read_gmsh_msh(std::string(TRACKBED_TEST_DATA_DIR) + "/gmsh_box_hex20.msh");
  tc::BoxMeshSpec spec;
  spec.lengths = {1.5, 0.5, 1.0};
  spec.nx = 3;
  spec.ny = 2;
  spec.nz = 2;
  const tc::Mesh box = tc::make_box_mesh(spec);
  const Eigen::VectorXd ug = clamped_solution(gm, "bottom", "top");
  const Eigen::VectorXd ub = clamped_solution(box, "z_min", "z_max");
  // Match nodes by position (Gmsh numbers them differently).
  std::map<std::array<long long, 3>, std::size_t> box_node;
  const auto key = [](const Eigen::Vector3d& x) {
    return std::array<long long, 3>{std::llround(x.x() * 1e9), std::llround(x.y() * 1e9),
                                    std::llround(x.z() * 1e9)};
  };
  for (std::size_t i = 0; i < box.nodes.size(); ++i) box_node[key(box.nodes[i])] = i;
  const double peak = ub.lpNorm<Eigen::Infinity>();
  ASSERT_GT(peak, 1e-4);
  double diff = 0;
  for (std::size_t i = 0; i < gm.nodes.size(); ++i) {
    const std::size_t j = box_node.at(key(gm.nodes[i]));
    for (int c = 0; c < 3; ++c)
      diff = std::max(diff, std::abs(ug[static_cast<Eigen::Index>(3 * i + c)] -
                                     ub[static_cast<Eigen::Index>(3 * j + c)]));
  }
  // Gmsh's coordinates carry ~1e-13 m of round-off; a wrong node order or face
  // mapping changes the solution at order one.
  EXPECT_LT(diff / peak, 1e-10) << "max difference " << diff << " m of peak " << peak << " m";
}
