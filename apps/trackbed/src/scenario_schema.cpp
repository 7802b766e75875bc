// The scenario schema: every key of a scenario file with its type, SI unit, range,
// default and doc (scenario_schema()), and the reference generated from it (the
// parsing of a scenario against it: scenario.cpp).
#include "trackbed/app/scenario.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>

namespace trackbed::app {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

KeySpec num(std::string name, std::string unit, std::string doc, KeyDefault def, double min = -kInf,
            double max = kInf, bool min_excl = false) {
  KeySpec k;
  k.name = std::move(name);
  k.type = KeyType::kFloat;
  k.unit = std::move(unit);
  k.doc = std::move(doc);
  k.fallback = std::move(def);
  k.min = min;
  k.max = max;
  k.min_exclusive = min_excl;
  return k;
}
KeySpec req(KeySpec k) {
  k.required = true;
  k.fallback = std::monostate{};
  return k;
}
KeySpec opt(KeySpec k) {
  k.fallback = std::monostate{};
  return k;
}
KeySpec integer(std::string name, std::string doc, std::int64_t def, double min, double max) {
  KeySpec k = num(std::move(name), "-", std::move(doc), def, min, max);
  k.type = KeyType::kInteger;
  return k;
}
KeySpec str(std::string name, std::string doc, KeyDefault def,
            std::vector<std::string> choices = {}) {
  KeySpec k;
  k.name = std::move(name);
  k.type = KeyType::kString;
  k.doc = std::move(doc);
  k.fallback = std::move(def);
  k.choices = std::move(choices);
  return k;
}
KeySpec boolean(std::string name, std::string doc, bool def) {
  KeySpec k;
  k.name = std::move(name);
  k.type = KeyType::kBoolean;
  k.doc = std::move(doc);
  k.fallback = def;
  return k;
}
KeySpec vec(std::string name, std::string unit, std::string doc, KeyDefault def, std::size_t len,
            double min = -kInf, double max = kInf) {
  KeySpec k = num(std::move(name), std::move(unit), std::move(doc), std::move(def), min, max);
  k.type = KeyType::kFloatArray;
  k.length = len;
  return k;
}
KeySpec rows(std::string name, std::string unit, std::string doc, KeyDefault def, std::size_t len) {
  KeySpec k = vec(std::move(name), std::move(unit), std::move(doc), std::move(def), len);
  k.type = KeyType::kFloatTable2D;
  return k;
}
KeySpec sub(std::string name, std::string doc, std::shared_ptr<const TableSpec> t,
            bool required = false) {
  KeySpec k;
  k.name = std::move(name);
  k.type = KeyType::kTable;
  k.doc = std::move(doc);
  k.table = std::move(t);
  k.required = required;
  return k;
}
KeySpec list(std::string name, std::string doc, std::shared_ptr<const TableSpec> t) {
  KeySpec k = sub(std::move(name), std::move(doc), std::move(t));
  k.type = KeyType::kTableArray;
  return k;
}
std::shared_ptr<const TableSpec> table(std::string doc, std::vector<KeySpec> keys) {
  auto t = std::make_shared<TableSpec>();
  t->doc = std::move(doc);
  t->keys = std::move(keys);
  return t;
}

using V3 = std::vector<double>;

std::shared_ptr<const TableSpec> build_schema() {
  auto scenario = table("What the scenario is.",
                        {req(str("name", "short name, used in logs and summaries", {})),
                         req(str("kind",
                                 "model kind: the reference track model, a DEM-only or an "
                                 "FEM-only model from primitives",
                                 {}, {"track", "dem", "fem"})),
                         str("description", "free text", std::string()),
                         integer("seed", "random seed (packing, shapes)", 1, 0, 4.0e18)});

  auto material = table(
      "A material. Give `density` or `unit_weight` (exactly one).",
      {opt(num("density", "kg/m^3", "mass density", {}, 1.0, 1e5)),
       opt(num("unit_weight", "N/m^3", "unit weight gamma (density = gamma / 9.81)", {}, 10.0,
               1e6)),
       // Required unless rigid (scenario.cpp asks for them with the schema's own
       // missing-key message: the rule involves two keys).
       opt(num("young_modulus", "Pa", "Young's modulus E (required unless `rigid`)", {}, 0.0, 1e13,
               true)),
       opt(num("poisson_ratio", "-", "Poisson's ratio v (required unless `rigid`)", {}, 0.0,
               0.499)),
       boolean("rigid",
               "a rigid DEM wall (E = +infinity, granular::Material::rigid): give no "
               "young_modulus or poisson_ratio; a sphere against it has its own E/(1-v^2) "
               "(docs/DESIGN.md eq. 23). For walls only (dem.plane, the track's sleeper), never "
               "stones or FE blocks",
               false),
       num("friction", "-", "DEM Coulomb friction coefficient mu (docs/DESIGN.md eq. 3)", 0.5, 0.0,
           2.0),
       num("restitution", "-", "DEM restitution coefficient e (calibrates A of eq. 1)", 0.5, 0.01,
           1.0),
       opt(num(
           "reference_impact_speed", "m/s",
           "normal impact speed at which `restitution` holds (A of eq. 1 is calibrated "
           "there); a pair takes the geometric mean of its two materials' speeds, the one given "
           "if only one gives one, else the engine's 1 m/s",
           {}, 0.0, 1e3, true)),
       str("contact_law", "DEM contact law", std::string("hertz_mindlin"),
           {"hertz_mindlin", "linear"}),
       num("normal_stiffness", "N/m", "linear law normal stiffness kn", 3.0e7, 0.0, 1e13, true),
       num("shear_stiffness", "N/m", "linear law shear stiffness ks", 2.6e6, 0.0, 1e13, true),
       str("model", "FE constitutive model", std::string("elastic"), {"elastic", "drucker_prager"}),
       num("cohesion", "Pa", "Drucker–Prager cohesion c", 0.0, 0.0, 1e9),
       num("friction_angle", "deg", "Drucker–Prager friction angle phi", 0.0, 0.0, 70.0),
       num("dilation_angle", "deg", "Drucker–Prager dilation angle psi (<= phi)", 0.0, 0.0, 70.0)});
  auto materials = std::make_shared<TableSpec>();
  materials->doc =
      "Materials by name. The track model uses `ballast`, `sleeper`, `embankment`, `foundation`.";
  materials->map_of = material;

  auto geometry = table(
      "Track cross-section (x longitudinal, y transverse, z up; origin at the lower-left corner of "
      "the foundation), docs/DESIGN.md §6.",
      {num("slice_width", "m", "width of the slice in y (roller y-faces)", 0.23, 0.0, 10.0, true),
       num("ballast_bottom_width", "m", "ballast trapezoid bottom (x)", 2.0, 0.0, 100.0, true),
       num("ballast_top_width", "m", "ballast trapezoid top (x)", 1.5, 0.0, 100.0, true),
       num("ballast_height", "m", "ballast layer height", 0.3, 0.0, 10.0, true),
       num("embankment_bottom_width", "m", "embankment trapezoid bottom (x)", 2.5, 0.0, 100.0,
           true),
       num("embankment_top_width", "m", "embankment trapezoid top (x)", 2.0, 0.0, 100.0, true),
       num("embankment_height", "m", "embankment height", 0.3, 0.0, 10.0, true),
       num("foundation_length", "m", "foundation length (x)", 4.0, 0.0, 1000.0, true),
       num("foundation_height", "m", "foundation height", 0.7, 0.0, 100.0, true)});

  auto ballast = table(
      "Ballast stones: clump templates (docs/DESIGN.md §3.1) and the packed layer.",
      {integer("template_count", "number of distinct clump shapes", 40, 1, 100000),
       integer("spheres_per_clump", "target spheres per clump N", 6, 1, 200),
       rows("gradation", "mm, %",
            "sieve table [sieve size mm, percent passing], ascending (default: the midpoints of "
            "the EN 13450 31.5/50 bands, as granular::SieveGradation::en13450_31_5_50())",
            std::vector<std::vector<double>>{
                {22.4, 0.0}, {31.5, 13.0}, {40.0, 47.5}, {50.0, 84.5}, {63.0, 100.0}},
            2),
       num("elongation", "-", "mean intermediate/long axis ratio b/a", 0.72, 0.1, 1.0),
       num("flatness", "-", "mean short/intermediate axis ratio c/b", 0.68, 0.1, 1.0),
       num("size_factor", "-",
           "intermediate stone size b per sieve size (1: b = sieve size; the reference model's "
           "1,727 clumps need 1.5, see docs/notes/clumps.md)",
           1.0, 0.2, 5.0),
       num("settle_duration", "s",
           "upper bound of each settling phase of the pour (the rest test of [rest] ends it); "
           "the phases at pour_young_modulus get sqrt(E / pour E) times as long, the same steps; "
           "at least 0.05 s, the ten rest intervals a phase runs before it is tested",
           0.5, 0.05, 100.0),
       num("pour_friction", "-",
           "inter-stone friction while pouring and in the first settle (and vibration); the "
           "stone's own friction is restored for the final settle (docs/DESIGN.md, the bed)",
           0.1, 0.0, 2.0),
       num("pour_young_modulus", "Pa",
           "the stones' Young's modulus while pouring, in the first settle and the vibration "
           "(the boundary's scaled alike), for a sqrt(E / pour E) larger DEM step there; the "
           "final settle runs at the real stiffness, so the bed handed on is in equilibrium "
           "with it (granular::BallastPackParams::pour_youngs_modulus). 0: the real stiffness "
           "throughout",
           0.0, 0.0, 1e13),
       num("pour_stiffening_time", "s",
           "with pour_young_modulus: the simulated time over which the soft stones are "
           "stiffened to their own modulus, geometrically and at the pour's friction, before the "
           "final settle; a jump at once sets the bed bouncing (docs/DESIGN.md, the bed)",
           0.1, 1e-3, 10.0),
       str("shoulders",
           "held: frictional planes along the trapezoid's slopes hold the shoulders (a deviation "
           "from the study's free 50-degree slopes, steeper than loose ballast stands); free: "
           "stones may roll onto the FE slopes and the foundation top",
           std::string("held"), {"held", "free"}),
       num("local_damping", "-", "Cundall local damping during pour and settle", 0.3, 0.0, 0.99),
       num("vibration_duration", "s",
           "vibration compaction of the poured bed (35 Hz, 0.8 g, as ballast stabilisers do) "
           "before trimming; 0: none",
           0.0, 0.0, 10.0),
       boolean("cache", "reuse a settled pack from the cache folder when inputs are unchanged",
               true),
       str("material", "material name of the stones", std::string("ballast"))});

  auto mesh = table(
      "FE mesh of embankment and foundation (hex20), generated or imported. The defaults give the "
      "reference 1,280 elements / 6,677 nodes.",
      {str("source", "where the mesh comes from", std::string("generated"),
           {"generated", "gmsh", "abaqus"}),
       str("file",
           "mesh file, relative to the scenario file: source = abaqus an Abaqus/CalculiX .inp "
           "deck (C3D20/C3D20R), gmsh a Gmsh MSH 4.1 ASCII file (20-node hexahedra); element "
           "blocks (physical volumes) 'foundation' and 'embankment', the face set (physical "
           "surface) 'embankment_top' (ballast.shoulders = \"free\": 'ballast_support'); "
           "messages name elements and nodes by the file's ids",
           std::string()),
       integer("elements_x_side",
               "generated mesh: foundation columns on each side of the embankment", 5, 1, 10000),
       integer("elements_x_embankment", "generated mesh: columns under and in the embankment", 20,
               1, 10000),
       integer("elements_y", "generated mesh: elements across the slice (y)", 4, 1, 10000),
       integer("elements_z_foundation", "generated mesh: element layers in the foundation", 8, 1,
               1000),
       integer("elements_z_embankment", "generated mesh: element layers in the embankment", 4, 1,
               1000),
       str("integration",
           "Gauss rule of the hex20 elements: \"full\" 3x3x3 (27 points, the reference model) "
           "or \"reduced\" 2x2x2 (8 points, as Abaqus/CalculiX C3D20R: about a third of the "
           "element work, and less over-stiff at plastic collapse); an imported Abaqus deck's "
           "element types must agree with it",
           std::string("full"), {"full", "reduced"})});

  auto boundary = table(
      "FE boundary conditions (docs/DESIGN.md §4: x-faces fixed in x, y-faces fixed in y, bottom "
      "fixed "
      "in z).",
      {str("x_faces", "x = const faces", std::string("roller"), {"roller", "fixed", "free"}),
       str("y_faces", "y = const faces", std::string("roller"), {"roller", "fixed", "free"}),
       str("bottom", "z = 0 face", std::string("roller"), {"roller", "fixed"})});

  auto sleeper =
      table("Rigid sleeper on the ballast top, loaded uniformly on its upper face.",
            {num("length", "m", "footprint along x", 1.5, 0.0, 10.0, true),
             num("width", "m", "footprint along y (<= slice width)", 0.23, 0.0, 10.0, true),
             num("height", "m", "height", 0.2, 0.0, 2.0, true),
             str("material", "material name", std::string("sleeper")),
             num("preload_fraction", "-",
                 "seating preload on the sleeper as a fraction of the peak slice load (ramped in, "
                 "held until the bed is at rest, then the settlement is zeroed)",
                 0.05, 0.0, 1.0),
             boolean("vertical_only", "constrain the sleeper to vertical translation", true)});

  auto section = table(
      "The track section (docs/DESIGN.md §9): `sleepers` sleepers in a row along y at "
      "load.train.sleeper_spacing under a rail (UIC60: E I = load.train.rail_bending_stiffness, "
      "60.21 kg/m) on rail pads, the train's wheels (load.train: its axles, speed, frequency and "
      "wheel_load) rolling along the rail; each sleeper's load is then a result. 1 sleeper: the "
      "slice of §6, loaded by the load rule. With more, geometry.slice_width must be sleepers x "
      "load.train.sleeper_spacing.",
      {integer("sleepers", "sleepers along y (1: the slice)", 1, 1, 1000),
       integer("elements_per_span", "rail beam elements between two sleepers", 4, 1, 64),
       boolean("cribs",
               "ballast between the sleepers up to their top (docs/DESIGN.md §9: the layer "
               "poured and settled, the sleepers laid on it, the cribs poured around them, "
               "trimmed at their top): geometry.ballast_height is then the whole bed's, the "
               "sleepers' top at its top, the layer under them ballast_height - sleeper.height; "
               "false: the sleepers on the bed's top, as the slice's",
               true),
       boolean("half",
               "model the half x <= foundation_length / 2 of the section, which is symmetric "
               "about that plane (the rail over the sleepers' middle): the plane a frictionless "
               "wall for the stones and a roller for the FE, the half sleepers held vertical, "
               "the rail there with half its bending stiffness and mass under half of each wheel "
               "load; the same results at half the cost",
               false),
       str("end_ground",
           "the ground under the extension's seats: \"follows\" the section's permanent "
           "settlement (its sleepers' mean, while no wheel is within 3 / beta of them), as the "
           "track beyond it would settle; \"fixed\": it stays, and the rail hangs the settled "
           "sleepers from their pads",
           std::string("follows"), {"follows", "fixed"}),
       str("end_stiffness",
           "the extension's support: \"measured\" on the section's own sleepers before the "
           "seating (two cycles of a rail seat's share DF P of a wheel, 0.05 s ramps and holds; "
           "the second unloading's stiffness), so that the track beyond is the section's track "
           "(an auto end_seats then reaches 3 / beta of it); \"track_modulus\": the load "
           "rule's load.train.track_modulus x sleeper spacing, stiffer or softer than the "
           "stones under the section (docs/DESIGN.md §9)",
           std::string("measured"), {"measured", "track_modulus"}),
       integer("end_seats",
               "rail seats beyond each end of the section on fixed supports of the track's own "
               "stiffness (k_eq = load.train.track_modulus x sleeper spacing per seat, a pad in "
               "series with a support): the rail runs on past the section's ends, so that its "
               "influence line is not cut and the wheels roll on from the extension (free rail "
               "ends put 9.5 % more on the middle sleeper at 5 sleepers; docs/DESIGN.md §9). "
               "-1: the least that reaches 3 / beta past each end",
               -1, -1, 1000),
       num("pad_stiffness", "N/m", "rail pad stiffness", 120.0e6, 0.0, 1e12, true),
       num("pad_damping", "N s/m", "rail pad damping", 50.0e3, 0.0, 1e9),
       num("ballast_damping", "N s/m",
           "the ballast's damping under each of the extension's seats (section.end_seats; per "
           "rail seat of the whole track, halved on a half section), between its sleeper and "
           "the ground: vehicle-track models put it near 60 kN s/m (Zhai, Wang and Lin 2004: "
           "58.8). The section's own sleepers get theirs from the stones' contacts; 0 leaves "
           "the rail ringing on the extension after each bogie",
           60.0e3, 0.0, 1e9)});

  auto train = table(
      "Train passage load (docs/DESIGN.md, the load rule): one peak per axle through the Hetenyi "
      "influence line, scaled to the slice's peak F = n_rs DF P w / s (w = "
      "geometry.slice_width) or to `peak_force` (the peak of one passage), repeated at "
      "`frequency`; trains that would overlap on the sleeper are refused. Defaults: "
      "CRH-type cars, seven of them (the longest set that passes in 1/0.36 Hz at 250 km/h).",
      {num("speed_kmh", "km/h", "train speed", 250.0, 0.0, 600.0, true),
       integer("cars", "cars in the set", 7, 1, 100),
       num("car_length", "m", "car length over couplers", 25.0, 1.0, 100.0),
       num("bogie_spacing", "m", "distance between bogie centres of a car", 17.5, 0.1, 100.0),
       num("axle_spacing", "m", "wheelbase of a bogie", 2.5, 0.1, 10.0),
       num("rail_bending_stiffness", "N m^2", "rail EI (UIC60: 210 GPa x 3055 cm^4)", 6.416e6, 0.0,
           1e10, true),
       num("track_modulus", "N/m^2", "support modulus k per rail", 5.0e7, 0.0, 1e11, true),
       num("wheel_load", "N", "dynamic wheel load P (15 t axle: 75 kN)", 75.0e3, 0.0, 1e8, true),
       num("distribution_factor", "-",
           "rail seat's share DF of a wheel load (0: from the beam on elastic foundation, "
           "DF = beta s / 2)",
           0.0, 0.0, 1.0),
       num("sleeper_spacing", "m", "sleeper spacing s", 0.6, 0.0, 10.0, true),
       integer("rail_seats", "rail seats n_rs the slice carries", 1, 1, 2),
       opt(num("peak_force", "N",
               "explicit peak force on the slice, overriding the load rule F = n_rs DF P w / s", {},
               0.0, 1e8, true)),
       num("frequency", "Hz", "repetition frequency of passages", 0.36, 0.0, 100.0, true),
       num("lead_distance", "m", "first axle's distance before the sleeper at cycle start", 5.0,
           0.0, 1000.0),
       boolean("uplift", "keep the negative lobes of the influence line", false)});
  auto haversine = table("Haversine cyclic load F = mean - amplitude cos(2 pi f t).",
                         {req(num("amplitude", "N", "half the peak-to-peak force", {}, 0.0, 1e9)),
                          req(num("mean", "N", "mean force", {}, -1e9, 1e9)),
                          req(num("frequency", "Hz", "frequency", {}, 0.0, 1000.0, true))});
  auto csv =
      table("Tabulated load history (CSV with a header), linearly interpolated.",
            {req(str("file", "CSV file, relative to the scenario file", {})),
             str("time_column", "header name of the time column [s]", std::string("time")),
             str("force_column", "header name of the force column [N]", std::string("force")),
             str("beyond", "after the last row", std::string("error"), {"error", "hold", "repeat"}),
             num("period", "s", "cycle period (0: the table's span)", 0.0, 0.0, 1e6),
             num("scale", "-", "factor applied to the force column", 1.0, -1e6, 1e6)});
  auto load =
      table("Load history on the sleeper (track) or the loaded face (fem).",
            {req(str("type", "kind of history", {}, {"train", "haversine", "csv", "none"})),
             sub("train", "train passage settings", train),
             sub("haversine", "haversine settings", haversine), sub("csv", "CSV settings", csv)});

  auto time =
      table("Time control.",
            {integer("cycles", "load cycles to run", 1, 0, 100000),
             num("dem_dt_factor", "-", "alpha of eq. (8): dt = alpha t_max (0.2 dense, 0.4 loose)",
                 0.2, 0.0, 1.0, true),
             integer("fe_dem_ratio",
                     "DEM steps per FE step (0: the largest that keeps the stiffest stone impact "
                     "on the embankment within 2 % of its energy, coupling::substep_limit; a "
                     "larger given ratio is warned about)",
                     0, 0, 100000),
             str("face_motion",
                 "how the DEM steps within an FE step see the embankment top move: "
                 "\"extrapolated\" at the last FE step's mean velocity (second order: about 3x "
                 "the automatic ratio of \"held\" at the same energy error) or \"held\" at the "
                 "last FE state (first order; robust to undamped high FE modes)",
                 std::string("extrapolated"), {"extrapolated", "held"}),
             num("dt", "s",
                 "dem: the explicit DEM step (0: from eq. 7-8; above eq. 7's bound refused); "
                 "fem: the FE step; track: not used (warned about)",
                 0.0, 0.0, 1.0),
             num("newton_tolerance", "-",
                 "track: relative residual tolerance of each FE step's Newton iteration (the "
                 "residual's norm at most tol x the step's force scale; the energy test uses "
                 "tol^2); the FE load is the DEM's sub-step average, noisy at ~1e-3 of that "
                 "scale (docs/DESIGN.md §6.7)",
                 1e-5, 0.0, 1e-3, true),
             num("seat_duration", "s",
                 "upper bound of the sleeper's seating under the preload (the rest test of [rest] "
                 "ends it)",
                 0.5, 0.0, 100.0),
             num("duration", "s", "dem/fem models: simulated time (0: cycles x load period)", 0.0,
                 0.0, 1e6)});

  auto rest = table(
      "The at-rest test (docs/DESIGN.md, the bed): the pour's settling phases and the sleeper's "
      "seating end when every measure is below its limit twice in a row `interval` apart.",
      {num("kinetic_energy", "-", "kinetic energy / (M g d), d the mean stone diameter", 1.0e-6,
           0.0, 1.0, true),
       num("unbalanced_force", "-",
           "mean |net force on a clump| / mean |contact force| (unbalanced-force ratio)", 0.01, 0.0,
           1.0, true),
       num("max_speed", "m/s", "fastest clump speed", 0.005, 0.0, 10.0, true),
       num("reaction_tolerance", "-",
           "|support reaction - (weight + sleeper load)| / (weight + sleeper load)", 0.005, 0.0,
           1.0, true),
       num("interval", "s", "simulated time between the two tests", 0.005, 0.0, 1.0, true),
       boolean("require", "refuse to load a bed that fails the test (false: warn and go on)",
               true)});

  auto damping = table(
      "Rayleigh damping of the track model's substructure, C = alpha M + beta K0, from a damping "
      "ratio at two frequencies (or given alpha and beta).",
      {num("ratio", "-", "damping ratio xi at both frequencies (soils: a few percent)", 0.05, 0.0,
           1.0),
       vec("frequencies", "Hz", "the two frequencies f1 < f2 where the ratio is met", V3{5.0, 50.0},
           2, 0.0, 1e4),
       opt(num("rayleigh_alpha", "1/s", "mass-proportional coefficient (overrides the ratio)", {},
               0.0, 1e6)),
       opt(num("rayleigh_beta", "s", "stiffness-proportional coefficient (overrides the ratio)", {},
               0.0, 1.0))});

  auto output = table(
      "What is written and how often.",
      {num("csv_interval", "s", "time-series row interval", 1.0e-3, 0.0, 1e6, true),
       num("vtk_interval", "s", "ParaView frame interval (0: at the minima and maxima of cycles)",
           0.0, 0.0, 1e6),
       [] {
         KeySpec k;
         k.name = "vtk_fields";
         k.type = KeyType::kStringArray;
         k.doc = "particle fields in the .vtp files";
         k.choices = {"radius", "clump", "velocity", "force"};
         k.fallback = std::vector<std::string>{"radius", "clump", "velocity", "force"};
         return k;
       }(),
       num("force_threshold", "N", "force chains: omit contacts below this force", 0.0, 0.0, 1e9),
       num("plastic_strain_threshold", "-",
           "track: the plastic zone holds the embankment's Gauss points whose accumulated "
           "equivalent plastic strain exceeds this (every yielded point: yielded_volume_m3)",
           1.0e-3, 0.0, 1.0),
       boolean("force_chains", "write force chains (.vtp line cells)", true),
       num("checkpoint_interval", "s", "wall-clock time between checkpoints", 300.0, 0.0, 1e6,
           true),
       boolean("figures", "make the PNG figures at the end (tools/plot_results.py)", true)});

  auto observation = table(
      "Observation points (docs/DESIGN.md §6): 6 on the embankment top at x, then 6 on the "
      "foundation "
      "top at the same x, y.",
      {vec("x", "m", "x positions", V3{1.0, 1.3, 1.6, 1.75, 1.9, 2.0}, 6, -1e3, 1e3),
       num("y", "m", "y position (0: mid-slice)", 0.0, 0.0, 1e3)});

  auto sphere =
      table("One DEM sphere (a one-sphere clump).",
            {req(vec("position", "m", "centre", {}, 3)),
             vec("velocity", "m/s", "initial velocity", V3{0, 0, 0}, 3),
             vec("spin", "rad/s", "initial angular velocity", V3{0, 0, 0}, 3),
             req(num("radius", "m", "radius", {}, 0.0, 100.0, true)),
             req(str("material", "material name", {})), boolean("fixed", "held in place", false)});
  auto plane = table("An infinite DEM wall.",
                     {req(vec("point", "m", "a point of the plane", {}, 3)),
                      req(vec("normal", "-", "normal towards the particles", {}, 3)),
                      req(str("material", "material name", {}))});
  auto pack = table("A generated pack: spheres on a jittered cubic lattice filling a box.",
                    {req(vec("min", "m", "box lower corner", {}, 3)),
                     req(vec("max", "m", "box upper corner", {}, 3)),
                     req(num("radius", "m", "sphere radius", {}, 0.0, 100.0, true)),
                     num("spacing", "-", "lattice pitch / diameter", 1.05, 1.0, 10.0),
                     num("jitter", "-", "random offset / radius", 0.02, 0.0, 0.5),
                     integer("count", "spheres (0: fill the box)", 0, 0, 1e8),
                     req(str("material", "material name", {}))});
  auto dem_probe = table("A probe written as CSV.",
                         {req(str("name", "column prefix", {})),
                          req(str("what", "what is probed", {}, {"sphere", "plane"})),
                          integer("index", "sphere or plane index (file order)", 0, 0, 1e9)});
  auto dem = table("DEM-only model from primitives (scenario.kind = \"dem\").",
                   {vec("gravity", "m/s^2", "gravity", V3{0, 0, -9.81}, 3),
                    list("sphere", "explicit spheres", sphere), list("plane", "walls", plane),
                    list("pack", "generated packs", pack), list("probe", "probes", dem_probe),
                    num("local_damping", "-", "Cundall local damping", 0.0, 0.0, 0.99)});

  auto block = table("A structured hex20 block [0, size].",
                     {req(vec("size", "m", "edge lengths x, y, z", {}, 3, 0.0, 1e4)),
                      vec("elements", "-", "elements along x, y, z", V3{4, 1, 4}, 3, 1, 1e4),
                      req(str("material", "material name", {}))});
  auto fem_probe = table(
      "A point probe (displacement and stress) written as CSV.",
      {req(str("name", "column prefix", {})), req(vec("point", "m", "physical point", {}, 3))});
  auto fem = table(
      "FEM-only model from primitives (scenario.kind = \"fem\"): a block, bottom fixed in z, sides "
      "on rollers, the load history as a uniform pressure on a top patch.",
      {sub("block", "the block", block, true),
       vec("load_patch", "m", "top patch [x0, x1, y0, y1] carrying the load (force / area)",
           V3{0, 0, 0, 0}, 4),
       boolean("gravity", "self-weight (geostatic start)", true),
       num("rayleigh_alpha", "1/s", "Rayleigh mass damping", 0.0, 0.0, 1e6),
       num("rayleigh_beta", "s", "Rayleigh stiffness damping", 0.0, 0.0, 1.0),
       list("probe", "probes", fem_probe)});

  return table(
      "A trackbed scenario.",
      {sub("scenario", "what the scenario is", scenario, true),
       sub("materials", "materials by name", materials, true),
       sub("geometry", "track geometry", geometry), sub("ballast", "ballast", ballast),
       sub("mesh", "FE mesh", mesh), sub("boundary", "FE boundary conditions", boundary),
       sub("sleeper", "sleeper", sleeper), sub("section", "track section", section),
       sub("load", "load history", load, true), sub("time", "time control", time, true),
       sub("rest", "the at-rest test", rest),
       sub("damping", "substructure damping (track)", damping), sub("output", "outputs", output),
       sub("observation", "observation points", observation), sub("dem", "DEM-only model", dem),
       sub("fem", "FEM-only model", fem)});
}

}  // namespace

const TableSpec& scenario_schema() {
  static const std::shared_ptr<const TableSpec> s = build_schema();
  return *s;
}

std::string scenario_reference_markdown() {
  std::string intro =
      "Generated by `trackbed schema` from the schema the program validates against: every key, "
      "its type, SI unit, allowed range and default. Unknown keys, wrong types, missing required "
      "keys and out-of-range values are refused with file:line:column.\n";
  std::string md = schema_markdown(scenario_schema(), "Scenario file reference");
  const auto nl = md.find('\n');
  return md.substr(0, nl + 1) + "\n" + intro + md.substr(nl + 1);
}

}  // namespace trackbed::app
