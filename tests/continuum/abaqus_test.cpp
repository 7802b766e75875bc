#include "trackbed/continuum/abaqus.hpp"

#include "trackbed/continuum/mesh_generator.hpp"
#include "trackbed/continuum/model.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tc = trackbed::continuum;

namespace {

void expect_same_mesh(const tc::Mesh& a, const tc::Mesh& b) {
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  for (std::size_t i = 0; i < a.nodes.size(); ++i)
    ASSERT_EQ(a.nodes[i], b.nodes[i]) << "node " << i;
  EXPECT_EQ(a.elements, b.elements);
  EXPECT_EQ(a.element_block, b.element_block);
  EXPECT_EQ(a.block_names, b.block_names);
  EXPECT_EQ(a.node_sets, b.node_sets);
  EXPECT_EQ(a.element_sets, b.element_sets);
  EXPECT_EQ(a.face_sets, b.face_sets);
}

tc::Mesh box_mesh(Eigen::Vector3d lengths, int nx) {
  tc::BoxMeshSpec spec;
  spec.lengths = lengths;
  spec.nx = nx;
  return tc::make_box_mesh(spec);
}

tc::Mesh parse(const std::string& text) {
  std::istringstream in(text);
  return tc::parse_abaqus_inp(in, "deck.inp");
}

void expect_refused(const std::string& text, const std::string& what) {
  try {
    (void)parse(text);
    ADD_FAILURE() << "deck accepted, expected: " << what;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos)
        << e.what() << "\n  wanted: " << what;
  }
}

// Two C3D20 elements sharing a face (a 2 x 1 x 1 block), written by hand in
// Abaqus style: comments, lower-case keywords, non-contiguous ids, continuation
// lines, GENERATE, set names inside sets, a surface over an element set and a
// step that the mesh reader skips.
std::string two_element_deck() {
  const tc::Mesh box = box_mesh({2.0, 1.0, 1.0}, 2);
  std::ostringstream d;
  d << "** hand-written test deck\n*Heading\n two bricks\n*node, nset=All\n";
  for (std::size_t i = 0; i < box.nodes.size(); ++i)
    d << 100 + 2 * i << ", " << box.nodes[i].x() << ",  " << box.nodes[i].y() << ", "
      << box.nodes[i].z() << "\n";
  d << "*Element, type=c3d20r, elset=Soil\n";
  for (std::size_t e = 0; e < 2; ++e) {
    d << 7 + 5 * e;
    for (std::size_t a = 0; a < 20; ++a)
      d << (a == 10 ? ",\n   " : ", ") << 100 + 2 * box.elements[e][a];
    d << "\n";
  }
  d << "*NSET, NSET=pair\n100, 102\n*nset,nset=pair_and_more\npair, 104\n"
    << "*ELSET, ELSET=both, GENERATE\n7, 12, 5\n"
    << "*Surface, name=Top, type=element\nboth, S2\n"
    << "*MATERIAL, NAME=M\n*ELASTIC\n1e9, 0.3\n*STEP\n*STATIC\n*BOUNDARY\npair, 1, 3\n*END STEP\n";
  return d.str();
}

}  // namespace

TEST(AbaqusInp, RoundTripOfTheReferenceMeshIsIdentical) {
  tc::Mesh mesh = tc::make_track_substructure_mesh();
  mesh.element_sets["first_column"] = {0, 30, 60};
  std::ostringstream out;
  tc::write_abaqus_inp(mesh, out);
  const tc::Mesh back = parse(out.str());
  expect_same_mesh(mesh, back);
  EXPECT_NO_THROW(tc::validate_mesh(back));
  // Writing the re-read mesh reproduces the text byte for byte.
  std::ostringstream again;
  tc::write_abaqus_inp(back, again);
  EXPECT_EQ(out.str(), again.str());
}

TEST(AbaqusInp, RoundTripKeepsCoordinatesBitExact) {
  tc::Mesh mesh = box_mesh({1.0 / 3.0, 1e-7, 12345.678901234567}, 1);
  mesh.nodes[3] = {-1.0 / 7.0, 2.0 / 3.0 * 1e-300, 6.02214076e23};
  std::ostringstream out;
  tc::write_abaqus_inp(mesh, out);
  expect_same_mesh(mesh, parse(out.str()));
}

TEST(AbaqusInp, ReadsAHandWrittenDeck) {
  const tc::Mesh m = parse(two_element_deck());
  const tc::Mesh box = box_mesh({2.0, 1.0, 1.0}, 2);
  ASSERT_EQ(m.nodes.size(), box.nodes.size());
  for (std::size_t i = 0; i < m.nodes.size(); ++i) EXPECT_EQ(m.nodes[i], box.nodes[i]);
  EXPECT_EQ(m.elements, box.elements);  // C3D20 order is ours: no permutation
  EXPECT_EQ(m.block_names, std::vector<std::string>{"Soil"});
  EXPECT_EQ(m.element_block, (std::vector<std::int32_t>{0, 0}));
  EXPECT_EQ(m.node_sets.at("All").size(), box.nodes.size());
  EXPECT_EQ(m.node_sets.at("pair"), (std::vector<std::int32_t>{0, 1}));
  EXPECT_EQ(m.node_sets.at("pair_and_more"), (std::vector<std::int32_t>{0, 1, 2}));
  EXPECT_EQ(m.element_sets.at("both"), (std::vector<std::int32_t>{0, 1}));
  // S2 is local face 1 (zeta = +1).
  EXPECT_EQ(m.face_sets.at("Top"), (std::vector<tc::FaceRef>{{0, 1}, {1, 1}}));
  EXPECT_NO_THROW(tc::validate_mesh(m));
}

// Issue 18: an element or node in a message carries the id of the user's
// deck, and a deck read and written keeps its numbering.
TEST(AbaqusInp, MessagesAndExportKeepTheDeckIds) {
  const tc::Mesh m = parse(two_element_deck());
  EXPECT_EQ(m.element_ids, (std::vector<std::int64_t>{7, 12}));
  ASSERT_EQ(m.node_ids.size(), m.nodes.size());
  for (std::size_t i = 0; i < m.nodes.size(); ++i)
    EXPECT_EQ(m.node_ids[i], static_cast<std::int64_t>(100 + 2 * i));
  std::ostringstream out;
  tc::write_abaqus_inp(m, out);
  const tc::Mesh back = parse(out.str());
  EXPECT_EQ(back.element_ids, m.element_ids);
  EXPECT_EQ(back.node_ids, m.node_ids);
  EXPECT_NE(out.str().find("\n12, "), std::string::npos) << out.str();
  // The second element (index 1, id 12) turned inside out: named 12.
  tc::Mesh inverted = m;
  auto& c = inverted.elements[1];
  for (int k = 0; k < 4; ++k) std::swap(c[k], c[k + 4]);
  for (int k = 8; k < 12; ++k) std::swap(c[k], c[k + 4]);
  try {
    tc::Model model(inverted, {tc::Region{tc::LinearElastic{1e6, 0.3}, 0.0}});
    ADD_FAILURE() << "inverted element accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(
        std::string(e.what()).rfind("Model: element 12 is inverted: Jacobian determinant -", 0), 0u)
        << e.what();
  }
  // A repeated node, named by the deck's ids: element 7 uses node 104 twice.
  tc::Mesh twice = m;
  twice.elements[0][3] = twice.elements[0][2];
  try {
    tc::validate_mesh(twice);
    ADD_FAILURE() << "repeated node accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              fmt::format("mesh: element 7 uses node {} twice (local nodes 2 and 3); a hex20 needs "
                          "20 distinct nodes",
                          100 + 2 * m.elements[0][2]));
  }
}

TEST(AbaqusInp, IncludeIsRelativeToTheIncludingFile) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("trackbed_abaqus_include_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir / "sub");
  {
    std::ofstream(dir / "sub" / "mesh.inp") << two_element_deck();
    std::ofstream(dir / "main.inp") << "*HEADING\nincluding\n*INCLUDE, INPUT=sub/mesh.inp\n"
                                    << "*NSET, NSET=late\n104\n";
  }
  const tc::Mesh m = tc::read_abaqus_inp(dir / "main.inp");
  EXPECT_EQ(m.elements.size(), 2u);
  EXPECT_EQ(m.node_sets.at("late"), std::vector<std::int32_t>{2});
  std::filesystem::remove_all(dir);
}

TEST(AbaqusInp, RefusesBadInputNamingFileAndLine) {
  expect_refused("*NODE\n1, 0, 0, 0\n*ELEMENT, TYPE=C3D8\n1, 1, 1, 1, 1, 1, 1, 1, 1\n",
                 "deck.inp:3: element type C3D8 is not supported");
  expect_refused("*NODE\n1, 0, 0, 0\n*ELEMENT, ELSET=x\n", "deck.inp:3: *ELEMENT without TYPE=");
  expect_refused("*NODE\n1, 0, 0, 0\n1, 1, 0, 0\n", "deck.inp:3: node 1 is defined twice");
  expect_refused("*NODE\n1, 0, zero, 0\n", "deck.inp:2: 'zero' is not a number");
  expect_refused("*NODE\n1, 0, 0, 0\n*ELEMENT, TYPE=C3D20\n1, 1, 2, 3\n",
                 "deck.inp:4: node 2 is not defined");
  expect_refused("*NODE\n1, 0, 0, 0\n*NSET, NSET=a\n1, b\n",
                 "deck.inp:4: 'b' is neither a node id nor a defined node set");
  expect_refused("*NODE\n1, 0, 0, 0\n*SURFACE, NAME=s, TYPE=NODE\n1\n",
                 "deck.inp:3: *SURFACE, TYPE=NODE is not supported");
  std::string deck = two_element_deck();
  deck += "*SURFACE, NAME=bad\n7, S7\n";
  const auto lines = std::count(deck.begin(), deck.end(), '\n');
  expect_refused(deck, "deck.inp:" + std::to_string(lines) + ": face label 'S7'");
  // Element data cut short by the next keyword: the error names where it started.
  expect_refused(
      "*NODE\n1, 0, 0, 0\n2, 1, 0, 0\n*ELEMENT, TYPE=C3D20\n1, 1, 2,\n*NSET, NSET=a\n1\n",
      "deck.inp:5: element data ends after 2 of its 20 nodes");
  try {
    (void)tc::read_abaqus_inp("/nonexistent/dir/model.inp");
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/model.inp"), std::string::npos);
  }
}

TEST(AbaqusInp, ExportRefusesUnwritableNames) {
  tc::Mesh mesh = tc::make_box_mesh({});
  mesh.node_sets["two words"] = {0};
  std::ostringstream out;
  EXPECT_THROW(tc::write_abaqus_inp(mesh, out), std::invalid_argument);
  mesh.node_sets.erase("two words");
  tc::AbaqusWriteOptions c3d8;
  c3d8.element_type = "C3D8";
  EXPECT_THROW(tc::write_abaqus_inp(mesh, out, c3d8), std::invalid_argument);
}
