#include "trackbed/continuum/vtu.hpp"

#include "mesh_test_support.hpp"
#include "trackbed/continuum/mesh_generator.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace tc = trackbed::continuum;
namespace fs = std::filesystem;

namespace {

// Closed-form fields of the node positions, which vtu_readback.py recomputes
// from the points VTK reads back.
std::vector<tc::VtuField> point_fields(const tc::Mesh& m) {
  std::vector<double> affine;
  std::vector<Eigen::Vector3d> u;
  std::vector<Eigen::Matrix<double, 6, 1>> sigma;
  for (const auto& x : m.nodes) {
    affine.push_back(x.x() + 2 * x.y() + 3 * x.z());
    u.emplace_back(x.x(), x.y() * x.y(), -x.z());
    Eigen::Matrix<double, 6, 1> s;
    s << x.x(), x.y(), x.z(), x.x() + x.y(), x.y() + x.z(), x.x() + x.z();
    sigma.push_back(s);
  }
  return {tc::scalar_field("affine", affine), tc::vector_field("u", u),
          tc::symmetric_tensor_field("sigma", sigma)};
}

std::vector<tc::VtuField> cell_fields(const tc::Mesh& m) {
  std::vector<double> vol, blk;
  for (std::size_t e = 0; e < m.elements.size(); ++e) {
    vol.push_back(tc::test::hex20_volume(m, e));
    blk.push_back(m.element_block[e]);
  }
  return {tc::scalar_field("volume", vol), tc::scalar_field("expected_block", blk)};
}

bool python_vtk_available() {
  return std::system("/usr/bin/python3 -c 'import vtk' > /dev/null 2>&1") == 0;
}

fs::path scratch_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("trackbed_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

}  // namespace

TEST(VtuWriter, HeaderDeclaresAppendedRawQuadraticHexahedra) {
  const fs::path dir = scratch_dir("vtu_header");
  const tc::Mesh m = tc::make_track_substructure_mesh();
  tc::write_vtu(dir / "a.vtu", m, point_fields(m));
  std::ifstream in(dir / "a.vtu", std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("<VTKFile type=\"UnstructuredGrid\""), std::string::npos);
  EXPECT_NE(text.find("NumberOfPoints=\"6677\" NumberOfCells=\"1280\""), std::string::npos);
  EXPECT_NE(text.find("<AppendedData encoding=\"raw\">"), std::string::npos);
  EXPECT_NE(text.find("Name=\"sigma\" NumberOfComponents=\"6\""), std::string::npos);
  // Appended bytes: 8 arrays with 8-byte headers; points 3*8*N, connectivity
  // 8*20*M, offsets 8*M, types M, block 4*M, fields (1+3+6)*8*N.
  const std::size_t np = 6677, nc = 1280;
  const std::size_t payload = 8 * 8 + 24 * np + 160 * nc + 8 * nc + nc + 4 * nc + 80 * np;
  const auto start = text.find("   _") + 4, end = text.rfind("\n  </AppendedData>");
  EXPECT_EQ(end - start, payload);
  fs::remove_all(dir);
}

TEST(VtuWriter, VtkReadsBackPointsCellsAndFields) {
  if (!python_vtk_available())
    GTEST_SKIP() << "python3-vtk9 is not installed (scripts/install-deps)";
  const fs::path dir = scratch_dir("vtu_readback");
  tc::TrackSubstructureSpec spec;
  spec.nx_side = 2;
  spec.nx_embankment = 6;
  spec.ny = 2;
  spec.nz_foundation = 3;
  spec.nz_embankment = 2;
  const tc::Mesh m = tc::make_track_substructure_mesh(spec);
  const auto pf = point_fields(m), cf = cell_fields(m);
  tc::PvdCollection series(dir / "series.pvd");
  for (int k = 0; k < 3; ++k) series.write_step(0.5 * k, m, pf, cf);
  EXPECT_EQ(series.size(), 3u);
  const fs::path first = dir / "series_000000.vtu";
  ASSERT_TRUE(fs::exists(first));
  const std::string cmd = "/usr/bin/python3 " + std::string(TRACKBED_TEST_DATA_DIR) +
                          "/vtu_readback.py " + first.string() + " " +
                          std::to_string(m.nodes.size()) + " " + std::to_string(m.elements.size()) +
                          " " + (dir / "series.pvd").string() + " 3 > " +
                          (dir / "log.txt").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  std::ifstream log(dir / "log.txt");
  const std::string out((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("OK"), std::string::npos) << out;
  fs::remove_all(dir);
}

TEST(VtuWriter, RefusesMismatchedFields) {
  const tc::Mesh m = tc::make_box_mesh({});
  const fs::path dir = scratch_dir("vtu_bad");
  std::vector<double> short_field(m.nodes.size() - 1, 0.0);
  const std::vector<tc::VtuField> bad{tc::scalar_field("p", short_field)};
  try {
    tc::write_vtu(dir / "bad.vtu", m, bad);
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("point field 'p' has 19 values but needs 20"),
              std::string::npos)
        << e.what();
  }
  std::vector<double> ok(m.nodes.size(), 0.0);
  const std::vector<tc::VtuField> twice{tc::scalar_field("p", ok), tc::scalar_field("p", ok)};
  EXPECT_THROW(tc::write_vtu(dir / "bad.vtu", m, twice), std::invalid_argument);
  EXPECT_THROW((void)tc::vector_field_from_dofs("u", Eigen::VectorXd::Zero(7)),
               std::invalid_argument);
  tc::PvdCollection pvd(dir / "t.pvd");
  pvd.add(1.0, dir / "a.vtu");
  EXPECT_THROW(pvd.add(0.5, dir / "b.vtu"), std::invalid_argument);
  fs::remove_all(dir);
}

// Resume: a collection keeps the first entries an earlier run segment wrote
// (times exact), and refuses a file that lists fewer.
TEST(VtuWriter, CollectionRestoresTheFramesOfAnEarlierSegment) {
  const fs::path dir = scratch_dir("pvd_restore");
  {
    tc::PvdCollection first(dir / "c.pvd");
    for (int k = 0; k < 3; ++k) first.add(0.1 * k + 1e-17 * k, dir / ("f&" + std::to_string(k)));
  }
  tc::PvdCollection again(dir / "c.pvd");
  again.restore(2);
  ASSERT_EQ(again.size(), 2u);
  EXPECT_EQ(again.time(1), 0.1 + 1e-17);
  EXPECT_EQ(again.file(1), "f&1");
  again.add(0.5, dir / "g");
  tc::PvdCollection third(dir / "c.pvd");
  third.restore(3);
  EXPECT_EQ(third.file(2), "g");
  try {
    tc::PvdCollection(dir / "c.pvd").restore(4);
    ADD_FAILURE() << "restored 4 frames from a collection of 3";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("lists 3 frames, but the checkpoint was written after 4"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(tc::PvdCollection(dir / "missing.pvd").restore(1), std::runtime_error);
  tc::PvdCollection empty(dir / "missing.pvd");
  empty.restore(0);
  EXPECT_EQ(empty.size(), 0u);
  fs::remove_all(dir);
}

TEST(VtuWriter, EngineeringShearIsHalved) {
  Eigen::Matrix<double, 6, 1> eps;
  eps << 1, 2, 3, 4, 6, 8;
  const std::vector<Eigen::Matrix<double, 6, 1>> v{eps};
  const auto f = tc::symmetric_tensor_field("eps", v, true);
  EXPECT_EQ(f.values, (std::vector<double>{1, 2, 3, 2, 3, 4}));
}

// Regression (issue 18): write_vtu wrote in place, so a failed write left a
// truncated file in the collection (or removed the frame it replaced). Now it
// writes a temporary and renames it: on a full disk (the temporary is a link
// to /dev/full) it throws naming the file and the cause, the earlier file is
// byte for byte as it was, and no temporary stays.
TEST(VtuWriter, FailedWriteKeepsTheEarlierFile) {
  const fs::path dir = scratch_dir("vtu_full_disk");
  const tc::Mesh m = tc::make_track_substructure_mesh();
  const fs::path p = dir / "a.vtu";
  tc::write_vtu(p, m, point_fields(m));
  std::ifstream in(p, std::ios::binary);
  const std::string before((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  fs::create_symlink("/dev/full", dir / "a.vtu.tmp");
  try {
    tc::write_vtu(p, m, point_fields(m), cell_fields(m));
    ADD_FAILURE() << "a write to a full disk succeeded";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find((dir / "a.vtu.tmp").string()), std::string::npos) << what;
    EXPECT_NE(what.find("No space left on device"), std::string::npos) << what;
  }
  std::ifstream again(p, std::ios::binary);
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(again)), std::istreambuf_iterator<char>()),
            before);
  EXPECT_FALSE(fs::exists(fs::symlink_status(dir / "a.vtu.tmp")));
  fs::remove_all(dir);
}
