// read_abaqus_deck: the analysis keywords against closed forms that hex20
// elements represent exactly, and the refusals (file:line, the keyword, a fix).
#include "trackbed/continuum/abaqus_deck.hpp"
#include "trackbed/continuum/abaqus.hpp"
#include "trackbed/continuum/mesh_generator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>
#include <stdexcept>
#include <string>

namespace tc = trackbed::continuum;

namespace {

/// A box of nx x 1 x nz C3D20 (node sets x_min ... z_max, block "box") as an .inp.
std::string box_inp(Eigen::Vector3d lengths, int nx, int nz, const std::string& type = "C3D20") {
  tc::BoxMeshSpec spec;
  spec.lengths = lengths;
  spec.nx = nx;
  spec.nz = nz;
  std::ostringstream out;
  tc::write_abaqus_inp(tc::make_box_mesh(spec), out, {type, ""});
  return out.str();
}

int line_count(const std::string& s) {
  return static_cast<int>(std::count(s.begin(), s.end(), '\n'));
}

tc::AbaqusDeck parse(const std::string& text) {
  std::istringstream in(text);
  return tc::parse_abaqus_deck(in, "deck.inp");
}

constexpr const char* kMaterial =
    "*MATERIAL, NAME=SOIL\n*ELASTIC\n5.E7, 0.3\n*DENSITY\n2000.\n"
    "*SOLID SECTION, ELSET=box, MATERIAL=SOIL\n";

/// The message of the std::runtime_error that parsing `text` throws.
std::string refusal(const std::string& text) {
  try {
    (void)parse(text);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

// A bar on rollers (x = 0, y = 0, z = 0) pulled by a prescribed ux = d on
// x = L: uniaxial stress, exact in hex20. Reaction E A d / L, contraction nu d W / L.
TEST(AbaqusDeck, PrescribedDisplacementGivesUniaxialStress) {
  const double e = 5e7, nu = 0.3, d = 2e-3, length = 2.0, width = 0.5, height = 0.4;
  const std::string text = box_inp({length, width, height}, 2, 1) + kMaterial +
                           "*BOUNDARY\nx_min, 1\ny_min, 2, 2\nz_min, 3, 3, 0.\n"
                           "*STEP\n*STATIC\n*BOUNDARY\nx_max, 1, 1, 2.E-3\n"
                           "*NODE PRINT, NSET=x_max\nU\n*END STEP\n";
  tc::AbaqusDeck deck = parse(text);
  const tc::AbaqusStaticSolution s = tc::solve_static(deck);
  ASSERT_TRUE(s.reports.back().converged);
  double pull = 0.0;
  for (const std::int32_t n : deck.model.node_set("x_max")) {
    EXPECT_EQ(s.displacement[3 * n], d);
    pull += s.reactions[3 * n];
  }
  EXPECT_NEAR(pull, e * width * height * d / length, 1e-9 * e * width * height * d / length);
  for (const std::int32_t n : deck.model.node_set("y_max"))
    EXPECT_NEAR(s.displacement[3 * n + 1], -nu * d * width / length, 1e-12);
  EXPECT_EQ(deck.load.norm(), 0.0);
}

// Self-weight of a laterally confined column (rollers on its sides and bottom):
// uz(z) = -rho g (H z - z^2 / 2) / M with the oedometric modulus
// M = E (1 - nu) / ((1 + nu)(1 - 2 nu)); quadratic in z, exact in hex20. The
// two layers are two sections of the same material, given GRAV separately.
TEST(AbaqusDeck, GravityOnAConfinedColumnGivesTheOedometricSettlement) {
  const double e = 5e7, nu = 0.3, rho = 2000.0, g = 9.81, h = 2.0;
  const std::string text = box_inp({0.5, 0.5, h}, 1, 2) +
                           "*ELSET, ELSET=LOW\n1\n*ELSET, ELSET=HIGH\n2\n"
                           "*MATERIAL, NAME=SOIL\n*DENSITY\n2000.\n*ELASTIC, TYPE=ISO\n5.E7, 0.3\n"
                           "*SOLID SECTION, ELSET=LOW, MATERIAL=SOIL\n"
                           "*SOLID SECTION, ELSET=HIGH, MATERIAL=soil\n"
                           "*BOUNDARY\nx_min, 1\nx_max, 1\ny_min, 2\ny_max, 2\nz_min, 3\n"
                           "*STEP\n*STATIC\n*DLOAD\nLOW, GRAV, 9.81, 0, 0, -1\n"
                           "HIGH, GRAV, 9.81, 0., 0., -1.\n*END STEP\n";
  tc::AbaqusDeck deck = parse(text);
  EXPECT_EQ(deck.model.mesh().block_names, (std::vector<std::string>{"LOW", "HIGH"}));
  EXPECT_TRUE(deck.model.mesh().element_sets.contains("box"));  // the *ELEMENT group
  const tc::AbaqusStaticSolution s = tc::solve_static(deck);
  const double m = e * (1 - nu) / ((1 + nu) * (1 - 2 * nu));
  for (std::size_t n = 0; n < deck.model.node_count(); ++n) {
    const double z = deck.model.mesh().nodes[n].z();
    EXPECT_NEAR(s.displacement[3 * static_cast<Eigen::Index>(n) + 2],
                -rho * g * (h * z - z * z / 2) / m, 1e-9 * rho * g * h * h / m)
        << "z " << z;
  }
}

TEST(AbaqusDeck, ReducedIntegrationForC3D20R) {
  const std::string tail = std::string(kMaterial) +
                           "*BOUNDARY\nz_min, 1, 3\n*STEP\n*STATIC\n*CLOAD\nz_max, 3, -1.\n"
                           "*END STEP\n";
  EXPECT_EQ(parse(box_inp({1, 1, 1}, 1, 1, "C3D20R") + tail).model.gauss_points_per_element(), 8);
  EXPECT_EQ(parse(box_inp({1, 1, 1}, 1, 1, "C3D20") + tail).model.gauss_points_per_element(), 27);
}

TEST(AbaqusDeck, RefusesWhatWouldChangeTheAnswer) {
  const std::string mesh = box_inp({2, 1, 1}, 2, 1);
  const int m = line_count(mesh);
  const std::string step = "*BOUNDARY\nx_min, 1, 3\n*STEP\n*STATIC\n*CLOAD\nx_max, 3, -1.\n";
  const std::string ok = mesh + kMaterial + step + "*END STEP\n";
  EXPECT_NO_THROW((void)parse(ok));
  // A material may follow the section that names it (Abaqus model data).
  EXPECT_NO_THROW((void)parse(mesh +
                              "*SOLID SECTION, ELSET=box, MATERIAL=SOIL\n*MATERIAL, NAME=SOIL\n" +
                              "*ELASTIC\n5.E7, 0.3\n" + step + "*END STEP\n"));
  struct Case {
    std::string text, expect;
  };
  const Case cases[] = {
      {mesh + "*AMPLITUDE, NAME=A\n0, 0, 1, 1\n" + kMaterial + step + "*END STEP\n",
       "deck.inp:" + std::to_string(m + 1) + ": keyword *AMPLITUDE is not supported"},
      {mesh + "*MATERIAL, NAME=SOIL\n*ELASTIC\n5.E7, 0.3\n*PLASTIC\n1e5, 0\n" + kMaterial,
       "deck.inp:" + std::to_string(m + 4) + ": keyword *PLASTIC"},
      {mesh + kMaterial + "*STEP, NLGEOM\n*STATIC\n*END STEP\n", "NLGEOM"},
      {mesh + kMaterial + "*BOUNDARY, AMPLITUDE=A\nx_min, 1, 3\n", "AMPLITUDE=A"},
      {mesh + kMaterial + "*CLOAD\nx_max, 3, -1.\n", "*CLOAD outside a step"},
      {ok + "*STEP\n*STATIC\n*END STEP\n", "a second *STEP"},
      {mesh + kMaterial + "*STEP\n*FREQUENCY\n10\n*END STEP\n", "one linear *STATIC step"},
      {mesh + kMaterial + step + "x_max, 3, -1.\n*END STEP\n", "is loaded again"},
      {mesh + kMaterial + "*STEP\n*STATIC\n*DLOAD\n1, P1NU, 1.\n*END STEP\n", "label P1NU"},
      {mesh + kMaterial + "*STEP\n*STATIC\n*DLOAD\n1, GRAV, 9.81, 0, 0, -1\n*END STEP\n",
       "GRAV does not give element 2 the same gravity"},
      {mesh + kMaterial + "*STEP\n*STATIC\n*DLOAD\n1, GRAV, 9.81, 0, 0, -2\n*END STEP\n",
       "not a unit vector"},
      {mesh + "*MATERIAL, NAME=SOIL\n*ELASTIC, TYPE=ORTHO\n", "TYPE=ORTHO"},
      {mesh + "*MATERIAL, NAME=SOIL\n*ELASTIC\n5.E7, 0.3, 0\n6.E7, 0.3, 100\n",
       "temperature-dependent *ELASTIC"},
      {mesh + kMaterial + step, "not closed; add *END STEP"},
      {mesh + kMaterial, "no *STEP"},
      {mesh +
           "*MATERIAL, NAME=SOIL\n*ELASTIC\n5.E7, 0.3\n*SOLID SECTION, ELSET=1, "
           "MATERIAL=SOIL\n" +
           step + "*END STEP\n",
       "element 2 has no *SOLID SECTION"},
      {mesh + "*MATERIAL, NAME=SOIL\n*ELASTIC\n5.E7, 0.3\n*SOLID SECTION, ELSET=box, "
              "MATERIAL=SOIL, ORIENTATION=OR\n",
       "ORIENTATION=OR"},
      {mesh + "*MATERIAL, NAME=SOIL\n*DENSITY\n1.\n*SOLID SECTION, ELSET=box, MATERIAL=SOIL\n" +
           step + "*END STEP\n",
       "material SOIL has no *ELASTIC"},
      {mesh + "*MATERIAL, NAME=SOIL\n*ELASTIC\n5.E7, 0.3\n*SOLID SECTION, ELSET=box, "
              "MATERIAL=SOIL\n*STEP\n*STATIC\n*DLOAD\nbox, GRAV, 9.81, 0, 0, -1\n*END STEP\n",
       "no *DENSITY"},
      {mesh + kMaterial + "*BOUNDARY\nx_min, 4, 6\n", "DOF '4' is not supported"},
      {mesh + "*NODE, SYSTEM=C\n999, 1, 2, 3\n", "*NODE, SYSTEM=C is not supported"},
      {mesh + kMaterial + "*EQUATION\n2\n1, 1, 1., 2, 1, -1.\n", "keyword *EQUATION"},
      {mesh + kMaterial + "*TRANSFORM, NSET=x_min\n1, 0, 0, 0, 1, 0\n", "keyword *TRANSFORM"},
      {mesh + kMaterial + "*STEP\n*STATIC\n*DSLOAD\nNOPE, P, 1.\n*END STEP\n",
       "'NOPE' is not a defined surface"},
      {mesh + kMaterial + "*STEP\n*STATIC\n*DSLOAD\nx_max, TRNOR, 1.\n*END STEP\n",
       "*DSLOAD label TRNOR is not supported"},
      {mesh + kMaterial + "*STEP\n*STATIC\n*DSLOAD\nx_max, P, 1.\n*DLOAD\n2, P4, 1.\n*END STEP\n",
       "face S4 of element 2 is loaded again"},
      {mesh + "*SOLID SECTION, ELSET=box, MATERIAL=ROCK\n*MATERIAL, NAME=SOIL\n*ELASTIC\n1, 0\n" +
           step + "*END STEP\n",
       "deck.inp:" + std::to_string(m + 1) +
           ": *SOLID SECTION names material ROCK, which the deck "
           "does not define"},
      {mesh + kMaterial + "*INITIAL CONDITIONS, TYPE=STRESS\n", "keyword *INITIAL CONDITIONS"},
      {ok + "*BOUNDARY\nx_min, 1, 3\n", "*BOUNDARY after *END STEP belongs to no step"},
      {ok + "*SOLID SECTION, ELSET=box, MATERIAL=SOIL\n", "*SOLID SECTION after the *STEP"},
      {mesh + "*NSET, NSET=FIX\n1\n" + kMaterial + "*BOUNDARY\nFIX, 1, 3\n*NSET, NSET=FIX\n2\n" +
           step + "*END STEP\n",
       "deck.inp:" + std::to_string(m + 10) + ": node set FIX had 1 members here and 2 at the end"},
  };
  for (const auto& c : cases) {
    const std::string msg = refusal(c.text);
    EXPECT_NE(msg.find(c.expect), std::string::npos) << "expected '" << c.expect << "' in: " << msg;
    EXPECT_EQ(msg.rfind("deck.inp", 0), 0U) << msg;  // names the file
  }
  // Mixed element types: refused, the two *ELEMENT lines named.
  std::string mixed = box_inp({1, 1, 1}, 1, 1);
  mixed += "*NODE\n";
  tc::BoxMeshSpec spec;
  spec.origin = {1, 0, 0};
  const tc::Mesh second = tc::make_box_mesh(spec);
  for (std::size_t n = 0; n < second.nodes.size(); ++n)
    mixed += std::to_string(100 + n) + ", " + std::to_string(second.nodes[n].x()) + ", " +
             std::to_string(second.nodes[n].y()) + ", " + std::to_string(second.nodes[n].z()) +
             "\n";
  mixed += "*ELEMENT, TYPE=C3D20R, ELSET=box\n2";
  for (std::size_t a = 0; a < 20; ++a) mixed += ", " + std::to_string(100 + second.elements[0][a]);
  mixed += "\n" + std::string(kMaterial) + "*STEP\n*STATIC\n*END STEP\n";
  EXPECT_NE(refusal(mixed).find("elements of type C3D20R in a deck of C3D20"), std::string::npos)
      << refusal(mixed);
}
