#include "trackbed/continuum/mesh_generator.hpp"

#include "trackbed/continuum/mesh_io.hpp"

#include "mesh_test_support.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <set>
#include <stdexcept>
#include <string>

namespace tc = trackbed::continuum;
using tc::test::face_vector_area;
using tc::test::hex20_volume;

namespace {

// Hex20 node count of a structured nx x ny x nz block.
std::size_t structured_hex20_nodes(std::size_t a, std::size_t b, std::size_t c) {
  return (a + 1) * (b + 1) * (c + 1) + a * (b + 1) * (c + 1) + (a + 1) * b * (c + 1) +
         (a + 1) * (b + 1) * c;
}

double block_volume(const tc::Mesh& m, int block) {
  double v = 0;
  for (std::size_t e = 0; e < m.elements.size(); ++e)
    if (m.element_block[e] == block) v += hex20_volume(m, e);
  return v;
}

template <class F>
void expect_throw_mentioning(F&& f, const std::string& what) {
  try {
    f();
    ADD_FAILURE() << "expected std::invalid_argument mentioning '" << what << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

template <class F>
void expect_throw_mentioning_runtime(F&& f, const std::string& what) {
  try {
    f();
    ADD_FAILURE() << "expected std::runtime_error mentioning '" << what << "'";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

}  // namespace

TEST(MeshGeneratorBox, Structured32x4x10HasReferenceCounts) {
  tc::BoxMeshSpec spec;
  spec.lengths = {4.0, 0.23, 1.0};
  spec.nx = 32;
  spec.ny = 4;
  spec.nz = 10;
  const tc::Mesh m = tc::make_box_mesh(spec);
  EXPECT_EQ(m.elements.size(), 1280u);
  EXPECT_EQ(m.nodes.size(), 6677u);
  EXPECT_NO_THROW(tc::validate_mesh(m));
}

TEST(MeshGeneratorBox, SetsLieOnTheirFacesAndVolumeIsExact) {
  tc::BoxMeshSpec spec;
  spec.lengths = {2.0, 0.5, 1.5};
  spec.origin = {-1.0, 3.0, 0.25};
  spec.nx = 3;
  spec.ny = 2;
  spec.nz = 4;
  const tc::Mesh m = tc::make_box_mesh(spec);
  ASSERT_EQ(m.elements.size(), 24u);
  ASSERT_EQ(m.nodes.size(), structured_hex20_nodes(3, 2, 4));
  tc::validate_mesh(m);
  EXPECT_NEAR(block_volume(m, 0), 2.0 * 0.5 * 1.5, 1e-12);

  const Eigen::Vector3d lo = spec.origin, hi = spec.origin + spec.lengths;
  const char* names[6] = {"x_min", "x_max", "y_min", "y_max", "z_min", "z_max"};
  const int axis[6] = {0, 0, 1, 1, 2, 2};
  const int elems_per_face[6] = {8, 8, 12, 12, 6, 6};
  for (int f = 0; f < 6; ++f) {
    const double plane = (f % 2 == 0) ? lo[axis[f]] : hi[axis[f]];
    // Every node on the plane is in the set, and only those.
    std::size_t on_plane = 0;
    for (const auto& x : m.nodes) on_plane += std::abs(x[axis[f]] - plane) < 1e-12;
    const auto& ns = m.node_sets.at(names[f]);
    EXPECT_EQ(ns.size(), on_plane) << names[f];
    for (auto n : ns) EXPECT_NEAR(m.nodes[static_cast<std::size_t>(n)][axis[f]], plane, 1e-12);
    // Faces: the outward vector areas sum to the face area times the outward unit normal.
    const auto& fs = m.face_sets.at(names[f]);
    EXPECT_EQ(fs.size(), static_cast<std::size_t>(elems_per_face[f])) << names[f];
    Eigen::Vector3d area = Eigen::Vector3d::Zero();
    for (const auto& fr : fs)
      area += face_vector_area(m, static_cast<std::size_t>(fr.element), fr.face);
    Eigen::Vector3d expected = Eigen::Vector3d::Zero();
    expected[axis[f]] = (f % 2 == 0 ? -1.0 : 1.0) * spec.lengths.prod() / spec.lengths[axis[f]];
    EXPECT_NEAR((area - expected).norm(), 0.0, 1e-12) << names[f];
  }
  EXPECT_EQ(m.face_sets.at("z_max").front().face, 1);  // the top uses local face 1
}

TEST(MeshGeneratorBox, RefusesBadInputNamingTheField) {
  tc::BoxMeshSpec spec;
  spec.nx = 0;
  expect_throw_mentioning([&] { (void)tc::make_box_mesh(spec); }, "BoxMeshSpec::nx");
  spec.nx = 1;
  spec.lengths.y() = -1.0;
  expect_throw_mentioning([&] { (void)tc::make_box_mesh(spec); }, "BoxMeshSpec::lengths.y");
}

TEST(MeshGeneratorTrack, DefaultHasTheReferenceCounts) {
  const tc::Mesh m = tc::make_track_substructure_mesh();
  EXPECT_EQ(m.elements.size(), 1280u);
  EXPECT_EQ(m.nodes.size(), 6677u);
  ASSERT_EQ(m.block_names.size(), 2u);
  EXPECT_EQ(m.block_names[0], "foundation");
  EXPECT_EQ(m.block_names[1], "embankment");
  EXPECT_EQ(std::count(m.element_block.begin(), m.element_block.end(), 0), 30 * 4 * 8);
  EXPECT_EQ(std::count(m.element_block.begin(), m.element_block.end(), 1), 20 * 4 * 4);
}

TEST(MeshGeneratorTrack, BlockVolumesEqualTheClosedForm) {
  for (const auto& spec :
       {tc::TrackSubstructureSpec{},
        tc::TrackSubstructureSpec{
            .nx_side = 2, .nx_embankment = 7, .ny = 1, .nz_foundation = 3, .nz_embankment = 5}}) {
    const tc::Mesh m = tc::make_track_substructure_mesh(spec);
    // Foundation: rectangle 4.0 x 0.7 times the slice; embankment: trapezoid (2.5 + 2.0)/2 * 0.3.
    EXPECT_NEAR(block_volume(m, 0), 4.0 * 0.7 * 0.23, 1e-12);
    EXPECT_NEAR(block_volume(m, 1), 0.5 * (2.5 + 2.0) * 0.3 * 0.23, 1e-12);
    for (std::size_t e = 0; e < m.elements.size(); ++e) ASSERT_GT(hex20_volume(m, e), 0.0);
  }
}

// The half-track cross-section (issue 21): the whole mesh's left half, node
// for node, with the centre line as the face x_max.
TEST(MeshGeneratorTrack, HalfIsTheLeftHalfOfTheWholeNodeForNode) {
  tc::TrackSubstructureSpec spec;
  const tc::Mesh whole = tc::make_track_substructure_mesh(spec);
  spec.half = true;
  const tc::Mesh half = tc::make_track_substructure_mesh(spec);
  EXPECT_NO_THROW(tc::validate_mesh(half));
  EXPECT_EQ(half.elements.size(), whole.elements.size() / 2);
  EXPECT_NEAR(block_volume(half, 0), 0.5 * 4.0 * 0.7 * 0.23, 1e-12);
  EXPECT_NEAR(block_volume(half, 1), 0.25 * (2.5 + 2.0) * 0.3 * 0.23, 1e-12);
  const auto key = [](const Eigen::Vector3d& x) { return std::array{x.x(), x.y(), x.z()}; };
  std::set<std::array<double, 3>> left, mid;
  for (const auto& x : whole.nodes) {
    if (x.x() <= 2.0) left.insert(key(x));
    if (x.x() == 2.0) mid.insert(key(x));
  }
  std::set<std::array<double, 3>> got;
  for (const auto& x : half.nodes) got.insert(key(x));
  EXPECT_EQ(got, left);  // the same coordinates, bit for bit
  std::set<std::array<double, 3>> xmax;
  for (auto n : half.node_sets.at("x_max"))
    xmax.insert(key(half.nodes[static_cast<std::size_t>(n)]));
  EXPECT_EQ(xmax, mid);
  // The centre plane's faces: every element layer of both blocks, outward +x.
  EXPECT_EQ(half.face_sets.at("x_max").size(), 4u * (8 + 4));
  EXPECT_EQ(half.face_sets.at("embankment_top").size(), 10u * 4);
  EXPECT_EQ(half.face_sets.at("embankment_slopes").size(), 4u * 4);
  EXPECT_EQ(half.face_sets.at("foundation_top").size(), 5u * 4);
  spec.nx_embankment = 7;
  expect_throw_mentioning([&] { (void)tc::make_track_substructure_mesh(spec); },
                          "TrackSubstructureSpec::nx_embankment = 7 is odd");
}

TEST(MeshGeneratorTrack, ConformingInterfaceWithoutDuplicateNodes) {
  const tc::TrackSubstructureSpec spec;
  const tc::Mesh m = tc::make_track_substructure_mesh(spec);
  EXPECT_NO_THROW(tc::validate_mesh(m));  // includes "no two coincident nodes"

  // Nodes shared by both blocks are exactly the interface nodes: the 8-node
  // quads of the 20 x 4 interface faces, (41 x 9 - 20 x 4) = 289 nodes.
  std::set<std::int32_t> in_f, in_e;
  for (std::size_t e = 0; e < m.elements.size(); ++e)
    for (auto n : m.elements[e]) (m.element_block[e] == 0 ? in_f : in_e).insert(n);
  std::vector<std::int32_t> shared;
  std::set_intersection(in_f.begin(), in_f.end(), in_e.begin(), in_e.end(),
                        std::back_inserter(shared));
  EXPECT_EQ(shared.size(), 289u);
  auto iface = m.node_sets.at("interface");
  std::sort(iface.begin(), iface.end());
  EXPECT_EQ(shared, iface);
  for (auto n : shared) EXPECT_NEAR(m.nodes[static_cast<std::size_t>(n)].z(), 0.7, 1e-14);

  // Every bottom face of the lowest embankment layer is, node for node, the
  // top face of a foundation element (so the blocks conform face by face).
  std::set<std::set<std::int32_t>> foundation_tops;
  for (std::size_t e = 0; e < m.elements.size(); ++e) {
    if (m.element_block[e] != 0) continue;
    std::set<std::int32_t> f;
    for (int a : tc::kHex20FaceNodes[1]) f.insert(m.elements[e][static_cast<std::size_t>(a)]);
    foundation_tops.insert(f);
  }
  int matched = 0;
  for (std::size_t e = 0; e < m.elements.size(); ++e) {
    if (m.element_block[e] != 1) continue;
    std::set<std::int32_t> f;
    for (int a : tc::kHex20FaceNodes[0]) f.insert(m.elements[e][static_cast<std::size_t>(a)]);
    if (m.nodes[static_cast<std::size_t>(*f.begin())].z() < 0.7 + 1e-12)
      matched += foundation_tops.count(f) ? 1 : -1000;
  }
  EXPECT_EQ(matched, 80);
}

TEST(MeshGeneratorTrack, TrapezoidAndSetsGeometry) {
  const tc::Mesh m = tc::make_track_substructure_mesh();
  // Embankment nodes lie inside the trapezoid, and the extreme columns on its
  // slopes x = 0.75 + (z - 0.7) * 0.25 / 0.3 (left) and its mirror (right).
  std::set<std::int32_t> emb;
  for (std::size_t e = 0; e < m.elements.size(); ++e)
    if (m.element_block[e] == 1) emb.insert(m.elements[e].begin(), m.elements[e].end());
  std::size_t on_slopes = 0;
  for (auto n : emb) {
    const auto& x = m.nodes[static_cast<std::size_t>(n)];
    ASSERT_GE(x.z(), 0.7 - 1e-14);
    ASSERT_LE(x.z(), 1.0 + 1e-14);
    const double left = 0.75 + (x.z() - 0.7) * 0.25 / 0.3, right = 4.0 - left;
    ASSERT_GE(x.x(), left - 1e-14);
    ASSERT_LE(x.x(), right + 1e-14);
    on_slopes += (std::abs(x.x() - left) < 1e-14) + (std::abs(x.x() - right) < 1e-14);
  }
  // Corner nodes: 5 layers x 5 y-positions; mid-edge: 4 layers x 5 + 5 x 4; times 2 sides.
  EXPECT_EQ(on_slopes, 2u * (5 * 5 + 4 * 5 + 5 * 4));

  // The top face set: 20 x 4 faces with local face 1, outward normal +z,
  // covering the 2.0 m x 0.23 m crest.
  const auto& top = m.face_sets.at("embankment_top");
  ASSERT_EQ(top.size(), 80u);
  Eigen::Vector3d area = Eigen::Vector3d::Zero();
  for (const auto& f : top) {
    EXPECT_EQ(f.face, 1);
    EXPECT_EQ(m.element_block[static_cast<std::size_t>(f.element)], 1);
    area += face_vector_area(m, static_cast<std::size_t>(f.element), f.face);
    for (int a : tc::kHex20FaceNodes[1])
      EXPECT_NEAR(
          m.nodes[static_cast<std::size_t>(
                      m.elements[static_cast<std::size_t>(f.element)][static_cast<std::size_t>(a)])]
              .z(),
          1.0, 1e-14);
  }
  EXPECT_NEAR((area - Eigen::Vector3d(0, 0, 2.0 * 0.23)).norm(), 0.0, 1e-12);

  // Roller node sets lie on their planes; x faces belong to the foundation only.
  for (auto n : m.node_sets.at("x_min")) EXPECT_EQ(m.nodes[static_cast<std::size_t>(n)].x(), 0.0);
  for (auto n : m.node_sets.at("x_max"))
    EXPECT_NEAR(m.nodes[static_cast<std::size_t>(n)].x(), 4.0, 1e-14);
  for (auto n : m.node_sets.at("y_max"))
    EXPECT_NEAR(m.nodes[static_cast<std::size_t>(n)].y(), 0.23, 1e-14);
  for (auto n : m.node_sets.at("bottom")) EXPECT_EQ(m.nodes[static_cast<std::size_t>(n)].z(), 0.0);
  // x_min: the 9 x 17 doubled-lattice points of the foundation's end face
  // minus the 4 x 8 face centres (not nodes of a hex20).
  EXPECT_EQ(m.node_sets.at("x_min").size(), 9u * 17u - 4u * 8u);
  EXPECT_EQ(m.node_sets.at("x_max").size(), 9u * 17u - 4u * 8u);
  EXPECT_EQ(m.node_sets.at("bottom").size(), structured_hex20_nodes(30, 4, 0));
  std::size_t y_min_expected = 0;
  for (const auto& x : m.nodes) y_min_expected += x.y() == 0.0;
  EXPECT_EQ(m.node_sets.at("y_min").size(), y_min_expected);
}

TEST(MeshGeneratorTrack, RefusesBadGeometryNamingTheField) {
  tc::TrackSubstructureSpec spec;
  spec.embankment_top = 3.0;
  expect_throw_mentioning([&] { (void)tc::make_track_substructure_mesh(spec); }, "embankment_top");
  spec = {};
  spec.embankment_bottom = 4.5;
  expect_throw_mentioning([&] { (void)tc::make_track_substructure_mesh(spec); },
                          "embankment_bottom");
  spec = {};
  spec.nz_embankment = 0;
  expect_throw_mentioning([&] { (void)tc::make_track_substructure_mesh(spec); }, "nz_embankment");
}

TEST(MeshValidation, NamesTheOffendingEntity) {
  tc::BoxMeshSpec spec;
  spec.nx = 2;
  const tc::Mesh good = tc::make_box_mesh(spec);
  {
    tc::Mesh m = good;
    m.elements[1][7] = 999;
    expect_throw_mentioning([&] { tc::validate_mesh(m); },
                            "element 2 local node 7 references node 999");
  }
  {
    tc::Mesh m = good;
    m.elements[0][3] = m.elements[0][5];
    expect_throw_mentioning([&] { tc::validate_mesh(m); }, "element 1 uses node");
  }
  {
    tc::Mesh m = good;
    m.nodes.push_back(m.nodes[4]);  // a duplicate, also unused
    expect_throw_mentioning([&] { tc::validate_mesh(m); }, "node 33 is used by no element");
    expect_throw_mentioning([&] { tc::validate_mesh(m, {.allow_unused_nodes = true}); },
                            "nodes 5 and 33 coincide");
  }
  {
    tc::Mesh m = good;
    m.node_sets["orphan"] = {};
    expect_throw_mentioning([&] { tc::validate_mesh(m); }, "node set 'orphan' is empty");
    m.node_sets["orphan"] = {1, 40};
    expect_throw_mentioning([&] { tc::validate_mesh(m); }, "node set 'orphan' references node 40");
  }
  {
    tc::Mesh m = good;
    m.face_sets["top"] = {{5, 1}};
    expect_throw_mentioning([&] { tc::validate_mesh(m); }, "face set 'top' references element 5");
    m.face_sets["top"] = {{1, 6}};
    expect_throw_mentioning([&] { tc::validate_mesh(m); }, "local face 6");
  }
  {
    tc::Mesh m = good;
    m.element_block[1] = 3;
    expect_throw_mentioning([&] { tc::validate_mesh(m); }, "element 2 has block 3");
  }
}

TEST(MeshIo, ReadAndWriteByExtension) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("trackbed_mesh_io_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const tc::Mesh mesh = tc::make_track_substructure_mesh();
  for (const char* ext : {".inp", ".msh"}) {
    const auto p = dir / (std::string("track") + ext);
    tc::write_mesh(mesh, p);
    const tc::Mesh back = tc::read_mesh(p);
    EXPECT_EQ(back.elements, mesh.elements) << ext;
    EXPECT_EQ(back.face_sets, mesh.face_sets) << ext;
    ASSERT_EQ(back.nodes.size(), mesh.nodes.size());
    for (std::size_t i = 0; i < mesh.nodes.size(); ++i) ASSERT_EQ(back.nodes[i], mesh.nodes[i]);
  }
  tc::write_mesh(mesh, dir / "track.vtu");
  EXPECT_TRUE(std::filesystem::exists(dir / "track.vtu"));
  expect_throw_mentioning_runtime([&] { (void)tc::read_mesh(dir / "track.stl"); },
                                  "unknown mesh format '.stl'");
  // A mesh file that parses but is invalid (here: a node no element uses) is
  // refused naming the file and the node.
  tc::Mesh bad = mesh;
  bad.nodes.emplace_back(9.0, 9.0, 9.0);
  tc::write_mesh(bad, dir / "bad.inp");
  expect_throw_mentioning_runtime([&] { (void)tc::read_mesh(dir / "bad.inp"); },
                                  "bad.inp: mesh: node 6678 is used by no element");
  std::filesystem::remove_all(dir);
}
