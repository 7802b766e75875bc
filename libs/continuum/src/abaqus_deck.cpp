// The analysis keywords of a linear static Abaqus/CalculiX deck (abaqus_deck.hpp)
// on top of the mesh reader (abaqus_reader.hpp): what the deck says is gathered
// while reading, checked, and turned into a Model and a load vector at the end.
#include "trackbed/continuum/abaqus_deck.hpp"

#include "abaqus_reader.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace trackbed::continuum {
namespace {

using abaqus_detail::DeckKeywords;
using abaqus_detail::DeckReader;
using abaqus_detail::to_double;
using abaqus_detail::to_int;
using abaqus_detail::upper;

struct MaterialCard {
  std::string name;  ///< as the deck spells it
  std::string where;
  std::optional<LinearElastic> elastic;
  std::optional<double> density;
};

struct SectionCard {
  std::string elset;     ///< as the deck spells it
  std::string material;  ///< as the deck spells it
  std::string material_key;
  std::vector<std::int32_t> elements;
  std::string where;
};

/// What the analysis keywords of the deck say, gathered line by line.
class AnalysisKeywords final : public DeckKeywords {
 public:
  void keyword(DeckReader& r, const std::string& name) override {
    keyword_ = name;
    data_lines_ = 0;
    keyword_where_ = r.where();
    const bool material_data = name == "ELASTIC" || name == "DENSITY" || name == "CONDUCTIVITY" ||
                               name == "SPECIFICHEAT" || name == "EXPANSION";
    if (!material_data) material_.clear();
    if (name == "HEADING" || name == "NODEPRINT" || name == "ELPRINT" || name == "NODEFILE" ||
        name == "ELFILE" || name == "NODEOUTPUT" || name == "ELEMENTOUTPUT" || name == "OUTPUT" ||
        name == "PREPRINT") {
      keyword_ = "SKIP";
    } else if (name == "MATERIAL") {
      r.allow_params("MATERIAL", {"NAME"}, "define the material by NAME= only");
      not_in_step(r, "*MATERIAL");
      const auto n = r.param("NAME");
      if (!n || n->empty()) r.fail("*MATERIAL without NAME=; name the material");
      material_ = upper(*n);
      if (materials_.contains(material_))
        r.fail(fmt::format("material {} is defined twice (first at {}); give each a unique NAME",
                           *n, materials_[material_].where));
      materials_[material_] = MaterialCard{*n, r.where(), {}, {}};
    } else if (material_data) {
      if (material_.empty())
        r.fail(fmt::format("*{} outside a material; put it under a *MATERIAL", name));
      if (name == "ELASTIC") {
        r.allow_params("ELASTIC", {"TYPE"}, "give isotropic constants E, nu");
        if (const auto t = r.param("TYPE"); t && upper(*t) != "ISO" && upper(*t) != "ISOTROPIC")
          r.fail(fmt::format(
              "*ELASTIC, TYPE={} is not supported: trackbed materials are isotropic; give "
              "TYPE=ISO with E, nu",
              *t));
      } else if (name == "DENSITY") {
        r.allow_params("DENSITY", {}, "give the density alone");
      } else {
        keyword_ = "SKIP";  // thermal data: no temperature field is read
      }
    } else if (name == "SOLIDSECTION") {
      r.allow_params("SOLID SECTION", {"ELSET", "MATERIAL"},
                     "an isotropic section needs ELSET= and MATERIAL= only");
      not_in_step(r, "*SOLID SECTION");
      const auto e = r.param("ELSET");
      const auto m = r.param("MATERIAL");
      if (!e || !m) r.fail("*SOLID SECTION needs ELSET= and MATERIAL=; give both");
      sections_.push_back(SectionCard{*e, *m, upper(*m), elements(r, *e), r.where()});
    } else if (name == "BOUNDARY") {
      r.allow_params("BOUNDARY", {"OP", "TYPE"},
                     "remove it (a linear static step applies the data lines' values)");
      after_step(r, "*BOUNDARY");
      if (const auto op = r.param("OP"); op && upper(*op) != "MOD")
        r.fail(fmt::format("*BOUNDARY, OP={} is not supported; use OP=MOD (the default)", *op));
      if (const auto t = r.param("TYPE"); t && upper(*t) != "DISPLACEMENT")
        r.fail(fmt::format("*BOUNDARY, TYPE={} is not supported; give displacements", *t));
    } else if (name == "STEP") {
      r.allow_params("STEP", {"INC", "NLGEOM"},
                     "trackbed solves one linear static step (small strain)");
      if (const auto nl = r.param("NLGEOM"); nl && upper(*nl) != "NO")
        r.fail(
            "*STEP, NLGEOM (large deformation) is not supported; remove NLGEOM: trackbed is "
            "small-strain");
      if (step_ != Step::kNone)
        r.fail(
            fmt::format("a second *STEP (the first at {}); trackbed reads one linear static "
                        "step: put its loads into one step",
                        step_where_));
      step_ = Step::kOpen;
      step_where_ = r.where();
    } else if (name == "STATIC") {
      r.allow_params("STATIC", {"SOLVER", "DIRECT"}, "remove the parameter");
      in_step(r, "*STATIC");
      if (procedure_) r.fail("a second procedure in the step; give one *STATIC per step");
      procedure_ = true;
    } else if (name == "CLOAD" || name == "DLOAD" || name == "DSLOAD") {
      r.allow_params(name, {"OP"},
                     "remove it (a linear static step applies the data lines' values)");
      if (const auto op = r.param("OP"); op && upper(*op) != "MOD")
        r.fail(fmt::format("*{}, OP={} is not supported; use OP=MOD (the default)", name, *op));
      in_step(r, "*" + name);
    } else if (name == "ENDSTEP") {
      if (step_ != Step::kOpen) r.fail("*END STEP without *STEP; open the step by *STEP");
      if (!procedure_)
        r.fail(fmt::format("the step at {} has no procedure; give *STATIC in it", step_where_));
      step_ = Step::kClosed;
    } else {
      const bool procedure = name == "FREQUENCY" || name == "DYNAMIC" || name == "BUCKLE" ||
                             name == "HEATTRANSFER" || name == "VISCO" || name == "MODALDYNAMIC" ||
                             name == "COUPLEDTEMPERATURE-DISPLACEMENT";
      r.fail(fmt::format(
          "keyword *{} is not supported: {}", r.keyword_text(),
          procedure ? "trackbed reads one linear *STATIC step; solve this procedure elsewhere"
                    : "it would change the answer and trackbed does not model it (abaqus_deck.hpp "
                      "lists what is read); remove it or solve the deck with CalculiX"));
    }
  }

  void data(DeckReader& r, const std::vector<std::string_view>& f) override {
    ++data_lines_;
    if (keyword_ == "SKIP") return;
    if (keyword_ == "MATERIAL") r.fail("*MATERIAL takes no data line; remove it");
    if (keyword_ == "ELASTIC") {
      if (data_lines_ > 1)
        r.fail(
            "temperature-dependent *ELASTIC (a second data line) is not supported; give one "
            "line E, nu");
      if (f.size() < 2 || f.size() > 3) r.fail("*ELASTIC data needs 'E, nu'");
      const double e = number(r, f[0], "Young's modulus"), nu = number(r, f[1], "Poisson's ratio");
      if (!(e > 0.0) || !(nu > -1.0 && nu < 0.5))
        r.fail(fmt::format("*ELASTIC E = {} Pa, nu = {}: need E > 0 and -1 < nu < 0.5", e, nu));
      materials_[material_].elastic = LinearElastic{e, nu};
    } else if (keyword_ == "DENSITY") {
      if (data_lines_ > 1)
        r.fail("temperature-dependent *DENSITY (a second data line) is not supported; give one");
      if (f.empty() || f.size() > 2) r.fail("*DENSITY data needs 'rho'");
      const double rho = number(r, f[0], "density");
      if (!(rho >= 0.0)) r.fail(fmt::format("*DENSITY {} kg/m^3 is negative; give rho >= 0", rho));
      materials_[material_].density = rho;
    } else if (keyword_ == "SOLIDSECTION") {
      r.fail(
          "*SOLID SECTION of 3D elements takes no data line (that is a 2D thickness); "
          "remove it");
    } else if (keyword_ == "STATIC") {
      if (data_lines_ > 1 || f.size() > 4)
        r.fail("*STATIC data is one line 'initial increment, period, min, max'");
      for (auto v : f)
        if (!v.empty()) number(r, v, "in *STATIC data");
    } else if (keyword_ == "BOUNDARY") {
      boundary(r, f);
    } else if (keyword_ == "CLOAD") {
      cload(r, f);
    } else if (keyword_ == "DLOAD") {
      dload(r, f);
    } else if (keyword_ == "DSLOAD") {
      dsload(r, f);
    } else if (keyword_ == "STEP" || keyword_ == "ENDSTEP") {
      r.fail(fmt::format("*{} takes no data line; remove it",
                         keyword_ == "STEP" ? "STEP" : "END STEP"));
    }
  }

  void end_of_data(DeckReader& r) override {
    if ((keyword_ == "ELASTIC" || keyword_ == "DENSITY") && data_lines_ == 0)
      r.fail_at_where(keyword_where_,
                      fmt::format("*{} without its data line; give {}", keyword_,
                                  keyword_ == "ELASTIC" ? "'E, nu'" : "the density"));
    keyword_.clear();
  }

  /// Refuses a set that grew after a keyword used it: the deck would mean the
  /// whole set, the keyword got the part defined above it.
  void check_sets(DeckReader& r) {
    for (const auto& [key, use] : set_uses_) {
      const std::size_t now = key.second == 'n'   ? r.nodes_of(key.first).size()
                              : key.second == 'e' ? r.elements_of(key.first).size()
                                                  : r.faces_of(key.first).size();
      if (now != use.first)
        DeckReader::fail_at_where(
            use.second, fmt::format("{} {} had {} members here and {} at the end of the deck; "
                                    "define a set fully before a keyword uses it",
                                    key.second == 'n'   ? "node set"
                                    : key.second == 'e' ? "element set"
                                                        : "surface",
                                    key.first, use.first, now));
    }
  }

  /// The model and load of the deck (after the whole input was read).
  AbaqusDeck build(Mesh mesh, const DeckReader& r, const std::string& source) {
    if (step_ == Step::kNone)
      throw std::runtime_error(fmt::format(
          "{}: the deck has no *STEP; add *STEP, *STATIC, its loads and *END STEP", source));
    if (step_ == Step::kOpen)
      throw std::runtime_error(
          fmt::format("{}: the *STEP is not closed; add *END STEP after its loads", step_where_));
    ModelOptions options;
    const auto& types = r.element_types();
    for (const auto& [t, where] : types)
      if (t != types.front().first)
        throw std::runtime_error(fmt::format(
            "{}: elements of type {} in a deck of {} (at {}); a model has one Gauss rule (C3D20 "
            "3x3x3, C3D20R 2x2x2): give all elements the same type",
            where, t, types.front().first, types.front().second));
    if (!types.empty() && types.front().first == "C3D20R")
      options.integration = Integration::Reduced;

    // Blocks = sections; the *ELEMENT ELSET groups stay as element sets.
    std::vector<std::int32_t> section_of(mesh.elements.size(), -1);
    for (std::size_t s = 0; s < sections_.size(); ++s)
      for (const std::int32_t e : sections_[s].elements) {
        auto& owner = section_of[static_cast<std::size_t>(e)];
        if (owner >= 0 && owner != static_cast<std::int32_t>(s))
          throw std::runtime_error(fmt::format(
              "{}: element {} is in this section and in the one at {}; give each element one "
              "*SOLID SECTION",
              sections_[s].where, element_id(mesh, e),
              sections_[static_cast<std::size_t>(owner)].where));
        owner = static_cast<std::int32_t>(s);
      }
    for (std::size_t e = 0; e < section_of.size(); ++e)
      if (section_of[e] < 0)
        throw std::runtime_error(
            fmt::format("{}: element {} has no *SOLID SECTION; give it a section with a material",
                        source, element_id(mesh, static_cast<std::int64_t>(e))));
    std::vector<Region> regions;
    std::vector<std::string> block_names;
    for (const auto& s : sections_) {
      if (!materials_.contains(s.material_key))
        throw std::runtime_error(fmt::format(
            "{}: *SOLID SECTION names material {}, which the deck does not define; define it by "
            "*MATERIAL, NAME={}",
            s.where, s.material, s.material));
      const MaterialCard& m = materials_.at(s.material_key);
      if (!m.elastic)
        throw std::runtime_error(fmt::format(
            "{}: material {} has no *ELASTIC; give '*ELASTIC' with 'E, nu'", m.where, m.name));
      regions.push_back(Region{*m.elastic, m.density.value_or(0.0)});
      block_names.push_back(s.elset);
    }
    for (std::size_t b = 0; b < mesh.block_names.size(); ++b) {
      const std::string& name = mesh.block_names[b];
      if (name == "default" || mesh.element_sets.contains(name) ||
          std::find(block_names.begin(), block_names.end(), name) != block_names.end())
        continue;
      auto& set = mesh.element_sets[name];
      for (std::size_t e = 0; e < mesh.elements.size(); ++e)
        if (mesh.element_block[e] == static_cast<std::int32_t>(b))
          set.push_back(static_cast<std::int32_t>(e));
    }
    mesh.block_names = std::move(block_names);
    mesh.element_block = std::move(section_of);

    // Gravity: one g on every element (Model::add_gravity covers the mesh).
    std::optional<Eigen::Vector3d> g;
    if (!gravity_.empty()) {
      for (std::size_t e = 0; e < mesh.elements.size(); ++e) {
        const auto it = gravity_.find(static_cast<std::int32_t>(e));
        if (it == gravity_.end() || (g && *g != it->second.first))
          throw std::runtime_error(fmt::format(
              "{}: GRAV does not give element {} the same gravity as the others (it covers "
              "part of the mesh or differs); trackbed applies one gravity to the whole mesh: give "
              "the same GRAV to every element",
              it == gravity_.end() ? gravity_.begin()->second.second : it->second.second,
              element_id(mesh, static_cast<std::int64_t>(e))));
        g = it->second.first;
        const MaterialCard& m =
            materials_.at(sections_[static_cast<std::size_t>(mesh.element_block[e])].material_key);
        if (!m.density)
          throw std::runtime_error(fmt::format(
              "{}: GRAV on material {} (element {}), which has no *DENSITY; give its "
              "density (defined at {})",
              it->second.second, m.name, element_id(mesh, static_cast<std::int64_t>(e)), m.where));
      }
    }

    Model model(std::move(mesh), std::move(regions), options);
    for (const auto& [dof, value] : boundary_)
      model.fix(static_cast<std::int32_t>(dof / 3), static_cast<int>(dof % 3), value);
    Eigen::VectorXd f = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model.dof_count()));
    for (const auto& [dof, load] : cload_) f[static_cast<Eigen::Index>(dof)] += load.first;
    if (g) model.add_gravity(*g, f);
    std::map<double, std::vector<FaceRef>> by_pressure;
    for (const auto& [face, p] : pressure_) by_pressure[p.first].push_back(face);
    for (const auto& [p, faces] : by_pressure) model.add_face_pressure(faces, p, f);
    return AbaqusDeck{std::move(model), std::move(f), source};
  }

 private:
  enum class Step { kNone, kOpen, kClosed };

  static double number(const DeckReader& r, std::string_view field, const char* what) {
    const auto v = to_double(field);
    if (!v || !std::isfinite(*v)) r.fail(fmt::format("'{}' is not a number ({})", field, what));
    return *v;
  }
  static int dof(const DeckReader& r, std::string_view field, const char* keyword) {
    const auto v = to_int(field);
    if (!v || *v < 1 || *v > 3)
      r.fail(
          fmt::format("*{} DOF '{}' is not supported: hex20 nodes carry displacements 1, 2, "
                      "3 (x, y, z) only; give one of those",
                      keyword, field));
    return static_cast<int>(*v) - 1;
  }
  void not_in_step(const DeckReader& r, const char* what) const {
    if (step_ != Step::kNone)
      r.fail(fmt::format("{} {} the *STEP (at {}); define it above the step", what,
                         step_ == Step::kOpen ? "inside" : "after", step_where_));
  }
  /// Model data given after the step would belong to no step.
  void after_step(const DeckReader& r, const char* what) const {
    if (step_ == Step::kClosed)
      r.fail(
          fmt::format("{} after *END STEP belongs to no step (trackbed reads one); move it "
                      "into the step at {} or above it",
                      what, step_where_));
  }
  void in_step(const DeckReader& r, const std::string& what) const {
    if (step_ != Step::kOpen)
      r.fail(fmt::format("{} outside a step; put it between *STEP and *END STEP", what));
  }

  /// Nodes of a data field (node id or set), the set's use recorded.
  std::vector<std::int32_t> nodes(DeckReader& r, std::string_view field) {
    auto out = r.nodes_of(field);
    if (!to_int(field))
      set_uses_.emplace(std::pair{std::string(field), 'n'}, std::pair{out.size(), r.where()});
    return out;
  }
  /// Elements of a data field (element id, set or block), the set's use recorded.
  std::vector<std::int32_t> elements(DeckReader& r, std::string_view field) {
    auto out = r.elements_of(field);
    if (!to_int(field))
      set_uses_.emplace(std::pair{std::string(field), 'e'}, std::pair{out.size(), r.where()});
    return out;
  }

  void boundary(DeckReader& r, const std::vector<std::string_view>& f) {
    if (f.size() < 2 || f.size() > 4)
      r.fail("*BOUNDARY data needs 'node or node set, first DOF[, last DOF[, value]]'");
    const int first = dof(r, f[1], "BOUNDARY");
    const int last = f.size() > 2 && !f[2].empty() ? dof(r, f[2], "BOUNDARY") : first;
    if (last < first) r.fail("*BOUNDARY last DOF below the first; give first <= last");
    const double value = f.size() > 3 && !f[3].empty() ? number(r, f[3], "displacement") : 0.0;
    for (const std::int32_t n : nodes(r, f[0]))
      for (int c = first; c <= last; ++c) boundary_[3 * static_cast<std::int64_t>(n) + c] = value;
  }

  void cload(DeckReader& r, const std::vector<std::string_view>& f) {
    if (f.size() != 3) r.fail("*CLOAD data needs 'node or node set, DOF, force'");
    const int c = dof(r, f[1], "CLOAD");
    const double v = number(r, f[2], "force");
    for (const std::int32_t n : nodes(r, f[0])) {
      const auto [it, fresh] =
          cload_.emplace(3 * static_cast<std::int64_t>(n) + c, std::pair{v, r.where()});
      if (!fresh)
        r.fail(
            fmt::format("node {} DOF {} is loaded again (first at {}): CalculiX adds such "
                        "loads, Abaqus replaces them; give one *CLOAD per node and DOF",
                        node_id(r.mesh(), n), c + 1, it->second.second));
    }
  }

  void dload(DeckReader& r, const std::vector<std::string_view>& f) {
    if (f.size() < 3) r.fail("*DLOAD data needs 'element or element set, label, magnitude'");
    const std::string label = upper(f[1]);
    const double v = number(r, f[2], "magnitude");
    const auto elements = this->elements(r, f[0]);
    if (label == "GRAV") {
      if (f.size() != 6) r.fail("*DLOAD GRAV data needs 'elements, GRAV, g, nx, ny, nz'");
      const Eigen::Vector3d n(number(r, f[3], "nx"), number(r, f[4], "ny"), number(r, f[5], "nz"));
      if (std::abs(n.norm() - 1.0) > 1e-6)
        r.fail(fmt::format("GRAV direction ({}, {}, {}) is not a unit vector; normalise it", n[0],
                           n[1], n[2]));
      for (const std::int32_t e : elements)
        if (!gravity_.emplace(e, std::pair{Eigen::Vector3d(v * n), r.where()}).second)
          r.fail(fmt::format("element {} gets GRAV twice (first at {}); give one",
                             element_id(r.mesh(), e), gravity_.at(e).second));
      return;
    }
    if (label.size() == 2 && label[0] == 'P' && label[1] >= '1' && label[1] <= '6') {
      if (f.size() != 3) r.fail("*DLOAD Pn data needs 'elements, Pn, pressure'");
      const auto face = static_cast<std::int8_t>(label[1] - '1');
      std::vector<FaceRef> faces;
      for (const std::int32_t e : elements) faces.push_back({e, face});
      add_pressure(r, faces, v);
      return;
    }
    r.fail(
        fmt::format("*DLOAD label {} is not supported; give GRAV or P1..P6 (uniform pressure "
                    "on face S1..S6)",
                    f[1]));
  }

  /// Pressure on faces, each loaded once.
  void add_pressure(const DeckReader& r, const std::vector<FaceRef>& faces, double p) {
    for (const FaceRef& face : faces) {
      const auto [it, fresh] = pressure_.emplace(face, std::pair{p, r.where()});
      if (!fresh)
        r.fail(
            fmt::format("face S{} of element {} is loaded again (first at {}): CalculiX adds "
                        "such loads, Abaqus replaces them; give one",
                        face.face + 1, element_id(r.mesh(), face.element), it->second.second));
    }
  }

  void dsload(DeckReader& r, const std::vector<std::string_view>& f) {
    if (f.size() != 3) r.fail("*DSLOAD data needs 'surface, P, pressure'");
    if (upper(f[1]) != "P")
      r.fail(fmt::format("*DSLOAD label {} is not supported; give P (uniform pressure)", f[1]));
    const double v = number(r, f[2], "pressure");
    const auto faces = r.faces_of(f[0]);
    set_uses_.emplace(std::pair{std::string(f[0]), 's'}, std::pair{faces.size(), r.where()});
    add_pressure(r, faces, v);
  }

  struct FaceLess {
    bool operator()(const FaceRef& a, const FaceRef& b) const {
      return a.element != b.element ? a.element < b.element : a.face < b.face;
    }
  };

  std::string keyword_, keyword_where_, material_, step_where_;
  int data_lines_ = 0;
  Step step_ = Step::kNone;
  bool procedure_ = false;
  std::map<std::string, MaterialCard> materials_;
  std::vector<SectionCard> sections_;
  std::map<std::int64_t, double> boundary_;                       ///< dof -> prescribed value [m]
  std::map<std::int64_t, std::pair<double, std::string>> cload_;  ///< dof -> force [N], where
  std::map<FaceRef, std::pair<double, std::string>, FaceLess> pressure_;     ///< [Pa], where
  std::map<std::int32_t, std::pair<Eigen::Vector3d, std::string>> gravity_;  ///< [m/s^2], where
  /// (set name, 'n'ode set / 'e'lement set / 's'urface) -> (size when first used, where).
  std::map<std::pair<std::string, char>, std::pair<std::size_t, std::string>> set_uses_;
};

}  // namespace

AbaqusDeck parse_abaqus_deck(std::istream& in, const std::string& source_name,
                             const std::filesystem::path& base_dir) {
  AnalysisKeywords analysis;
  DeckReader reader(&analysis);
  reader.read(in, source_name, base_dir);
  reader.finish();
  analysis.check_sets(reader);
  Mesh mesh = reader.take();
  std::erase_if(mesh.node_sets, [](const auto& kv) { return kv.second.empty(); });
  std::erase_if(mesh.element_sets, [](const auto& kv) { return kv.second.empty(); });
  std::erase_if(mesh.face_sets, [](const auto& kv) { return kv.second.empty(); });
  return analysis.build(std::move(mesh), reader, source_name);
}

AbaqusDeck read_abaqus_deck(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in)
    throw std::runtime_error(
        fmt::format("{}: cannot open the Abaqus/CalculiX deck (check the path)", path.string()));
  return parse_abaqus_deck(in, path.string(), path.parent_path());
}

AbaqusStaticSolution solve_static(AbaqusDeck& deck, const NewtonOptions& options) {
  StaticSolver solver(deck.model, options);
  AbaqusStaticSolution out;
  out.reports = solver.solve(deck.load, 1);
  out.displacement = solver.displacement();
  out.reactions = solver.reactions();
  return out;
}

}  // namespace trackbed::continuum
