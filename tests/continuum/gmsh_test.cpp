#include "trackbed/continuum/gmsh.hpp"

#include "mesh_test_support.hpp"
#include "trackbed/continuum/mesh_generator.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tc = trackbed::continuum;

namespace {

// Gmsh computes the nodes it inserts (here by extrusion) with round-off of
// about 1e-13 m and writes them with 16 digits; a wrong node permutation is
// off by a quarter of an element (>= 0.125 m).
constexpr double kGmshRoundOff = 1e-12;

const std::string kBoxFile = std::string(TRACKBED_TEST_DATA_DIR) + "/gmsh_box_hex20.msh";

tc::Mesh generated_box() {
  tc::BoxMeshSpec spec;
  spec.lengths = {1.5, 0.5, 1.0};
  spec.nx = 3;
  spec.ny = 2;
  spec.nz = 2;
  return tc::make_box_mesh(spec);
}

// Key of a point for matching nodes of two meshes of the same geometry.
std::array<long long, 3> key(const Eigen::Vector3d& x) {
  return {std::llround(x.x() * 1e9), std::llround(x.y() * 1e9), std::llround(x.z() * 1e9)};
}

void expect_refused(const std::string& text, const std::string& what) {
  std::istringstream in(text);
  try {
    (void)tc::parse_gmsh_msh(in, "mesh.msh");
    ADD_FAILURE() << "accepted, expected: " << what;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos)
        << e.what() << "\n  wanted: " << what;
  }
}

}  // namespace

// tests/data/gmsh_box_hex20.msh was written by Gmsh 4.8 itself from
// tests/data/gmsh_box_hex20.geo (type-17 hexahedra, physical groups).
TEST(GmshImport, RealGmshFileMatchesTheGeneratedBox) {
  const tc::Mesh m = tc::read_gmsh_msh(kBoxFile);
  const tc::Mesh g = generated_box();
  ASSERT_EQ(m.nodes.size(), g.nodes.size());
  ASSERT_EQ(m.elements.size(), g.elements.size());
  EXPECT_NO_THROW(tc::validate_mesh(m));
  EXPECT_EQ(m.block_names, std::vector<std::string>{"soil"});

  // Same node positions.
  std::map<std::array<long long, 3>, std::int32_t> gen_node;
  for (std::size_t i = 0; i < g.nodes.size(); ++i)
    gen_node[key(g.nodes[i])] = static_cast<std::int32_t>(i);
  std::vector<std::int32_t> to_gen(m.nodes.size());
  for (std::size_t i = 0; i < m.nodes.size(); ++i) {
    const auto it = gen_node.find(key(m.nodes[i]));
    ASSERT_NE(it, gen_node.end()) << "imported node " << i << " is not a node of the box";
    to_gen[i] = it->second;
  }
  // After the order conversion every mid-edge node is the midpoint of the
  // corners of its edge in mesh.hpp's order (a wrong permutation puts
  // mid-edge nodes on the wrong edges), the elements have positive volume,
  // and each is, node for node, an element of the generated box.
  const int edges[12][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 0}, {4, 5}, {5, 6},
                            {6, 7}, {7, 4}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
  std::set<std::array<std::int32_t, 20>> generated(g.elements.begin(), g.elements.end());
  double volume = 0;
  for (std::size_t e = 0; e < m.elements.size(); ++e) {
    const auto& c = m.elements[e];
    for (int k = 0; k < 12; ++k) {
      const Eigen::Vector3d mid = 0.5 * (m.nodes[static_cast<std::size_t>(c[edges[k][0]])] +
                                         m.nodes[static_cast<std::size_t>(c[edges[k][1]])]);
      EXPECT_NEAR((m.nodes[static_cast<std::size_t>(c[8 + k])] - mid).norm(), 0.0, kGmshRoundOff)
          << "element " << e << " mid-edge node " << 8 + k;
    }
    const double v = tc::test::hex20_volume(m, e);
    EXPECT_NEAR(v, 0.75 / 12, kGmshRoundOff);
    volume += v;
    std::array<std::int32_t, 20> mapped{};
    for (std::size_t a = 0; a < 20; ++a) mapped[a] = to_gen[static_cast<std::size_t>(c[a])];
    EXPECT_TRUE(generated.count(mapped)) << "element " << e;
  }
  EXPECT_NEAR(volume, 0.75, 12 * kGmshRoundOff);

  // Physical surfaces -> face sets with the outward orientation of mesh.hpp.
  ASSERT_EQ(m.face_sets.at("top").size(), 6u);
  ASSERT_EQ(m.face_sets.at("bottom").size(), 6u);
  Eigen::Vector3d top = Eigen::Vector3d::Zero(), bottom = Eigen::Vector3d::Zero();
  for (const auto& f : m.face_sets.at("top")) {
    EXPECT_EQ(f.face, 1);
    top += tc::test::face_vector_area(m, static_cast<std::size_t>(f.element), f.face);
  }
  for (const auto& f : m.face_sets.at("bottom")) {
    EXPECT_EQ(f.face, 0);
    bottom += tc::test::face_vector_area(m, static_cast<std::size_t>(f.element), f.face);
  }
  EXPECT_NEAR((top - Eigen::Vector3d(0, 0, 0.75)).norm(), 0.0, 6 * kGmshRoundOff);
  EXPECT_NEAR((bottom - Eigen::Vector3d(0, 0, -0.75)).norm(), 0.0, 6 * kGmshRoundOff);

  // Node sets: surfaces give 7 x 5 - 3 x 2 = 29 nodes each, the edge curve 7, the point 1.
  EXPECT_EQ(m.node_sets.at("top").size(), 29u);
  EXPECT_EQ(m.node_sets.at("bottom").size(), 29u);
  for (auto n : m.node_sets.at("top"))
    EXPECT_NEAR(m.nodes[static_cast<std::size_t>(n)].z(), 1.0, kGmshRoundOff);
  ASSERT_EQ(m.node_sets.at("bottom_front_edge").size(), 7u);
  for (auto n : m.node_sets.at("bottom_front_edge")) {
    EXPECT_NEAR(m.nodes[static_cast<std::size_t>(n)].y(), 0.0, kGmshRoundOff);
    EXPECT_NEAR(m.nodes[static_cast<std::size_t>(n)].z(), 0.0, kGmshRoundOff);
  }
  ASSERT_EQ(m.node_sets.at("origin").size(), 1u);
  EXPECT_EQ(m.nodes[static_cast<std::size_t>(m.node_sets.at("origin")[0])],
            Eigen::Vector3d::Zero());
}

TEST(GmshExport, RoundTripIsIdentical) {
  const tc::Mesh mesh = tc::make_track_substructure_mesh();
  std::stringstream s;
  tc::write_gmsh_msh(mesh, s);
  const tc::Mesh back = tc::parse_gmsh_msh(s, "roundtrip.msh");
  ASSERT_EQ(back.nodes.size(), mesh.nodes.size());
  for (std::size_t i = 0; i < mesh.nodes.size(); ++i) ASSERT_EQ(back.nodes[i], mesh.nodes[i]);
  EXPECT_EQ(back.elements, mesh.elements);  // permuted to Gmsh order and back
  EXPECT_EQ(back.element_block, mesh.element_block);
  EXPECT_EQ(back.block_names, mesh.block_names);
  EXPECT_EQ(back.face_sets, mesh.face_sets);
  // Each face set also comes back as the node set of its faces' nodes.
  for (const auto& [name, faces] : mesh.face_sets) {
    std::set<std::int32_t> nodes;
    for (const auto& f : faces)
      for (int a : tc::kHex20FaceNodes[static_cast<std::size_t>(f.face)])
        nodes.insert(
            mesh.elements[static_cast<std::size_t>(f.element)][static_cast<std::size_t>(a)]);
    EXPECT_EQ(back.node_sets.at(name), std::vector<std::int32_t>(nodes.begin(), nodes.end()))
        << name;
  }
  EXPECT_NO_THROW(tc::validate_mesh(back));
}

// Issue 18: the file's tags are the ids that messages name, and survive a
// write and a read; an exported mesh without ids is numbered index + 1.
TEST(GmshExport, KeepsTheElementAndNodeTags) {
  tc::Mesh mesh = generated_box();
  std::stringstream plain;
  tc::write_gmsh_msh(mesh, plain);
  const tc::Mesh numbered = tc::parse_gmsh_msh(plain, "plain.msh");
  for (std::size_t e = 0; e < mesh.elements.size(); ++e)
    EXPECT_EQ(numbered.element_ids[e], static_cast<std::int64_t>(e + 1));
  for (std::size_t e = 0; e < mesh.elements.size(); ++e)
    mesh.element_ids.push_back(static_cast<std::int64_t>(500 + 3 * e));
  for (std::size_t i = 0; i < mesh.nodes.size(); ++i)
    mesh.node_ids.push_back(static_cast<std::int64_t>(10 + 2 * i));
  std::stringstream s;
  tc::write_gmsh_msh(mesh, s);
  const tc::Mesh back = tc::parse_gmsh_msh(s, "tags.msh");
  EXPECT_EQ(back.element_ids, mesh.element_ids);
  EXPECT_EQ(back.node_ids, mesh.node_ids);
  EXPECT_EQ(back.elements, mesh.elements);
  EXPECT_EQ(back.face_sets, mesh.face_sets);
  tc::Mesh twice = back;
  twice.elements[1][3] = twice.elements[1][2];
  try {
    tc::validate_mesh(twice);
    ADD_FAILURE() << "repeated node accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              fmt::format("mesh: element 503 uses node {} twice (local nodes 2 and 3); a hex20 "
                          "needs 20 distinct nodes",
                          10 + 2 * back.elements[1][2]));
  }
}

TEST(GmshImport, RefusesUnsupportedInputNamingTheLine) {
  expect_refused("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n", "mesh.msh:2: MSH version 2.2");
  expect_refused("$MeshFormat\n4.1 1 8\n$EndMeshFormat\n", "mesh.msh:2: binary MSH");
  expect_refused("$Nodes\n", "mesh.msh:1: the file must begin with $MeshFormat");
  const std::string head = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n";
  expect_refused(head + "$Nodes\n1 2 1 2\n3 1 0 2\n1\n2\n0 0 0\n1 x 0\n$EndNodes\n",
                 "mesh.msh:10: 'x' is not a number");
  expect_refused(head +
                     "$Nodes\n1 1 1 1\n3 1 0 1\n1\n0 0 0\n$EndNodes\n$Elements\n1 1 1 1\n"
                     "3 1 5 1\n1 1 1 1 1 1 1 1 1\n$EndElements\n",
                 "mesh.msh:12: volume elements of Gmsh type 5 are not supported");
  expect_refused(head + "$Nodes\n1 1 1 1\n3 1 0 1\n1\n0 0 0\n", "the file is truncated");
  // A hexahedron naming a node that $Nodes lacks.
  std::string bad = head +
                    "$Nodes\n1 1 1 1\n3 1 0 1\n1\n0 0 0\n$EndNodes\n$Elements\n1 1 1 1\n"
                    "3 1 17 1\n1";
  for (int i = 0; i < 20; ++i) bad.append(fmt::format(" {}", i + 1));
  expect_refused(bad + "\n$EndElements\n", "mesh.msh:12: element node 2 is not in $Nodes");
}
