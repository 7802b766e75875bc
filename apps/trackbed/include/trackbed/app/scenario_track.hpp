#pragma once
/// \file
/// The track model's sections of a scenario (DESIGN.md §6), typed: [geometry],
/// [ballast], [mesh], [sleeper], [rest], [damping] and [observation]. The
/// loader (scenario.cpp) fills them once from the validated table, defaults
/// included; the schema (scenario_schema.cpp) is the one source of their keys,
/// units, ranges and defaults, so the initialisers here are only zeros.
/// Every kind's scenario carries them (the schema fills absent tables in), but
/// only the track model reads them.

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace trackbed::app {

/// The track cross-section of [geometry] (x longitudinal, y transverse, z up;
/// origin at the lower-left corner of the foundation). Invariants (refused by
/// the loader otherwise): embankment_top_width <= embankment_bottom_width <=
/// foundation_length, ballast_top_width <= ballast_bottom_width <=
/// embankment_top_width.
struct Geometry {
  double slice_width = 0.0;              ///< width of the slice in y (roller y-faces) [m]
  double ballast_bottom_width = 0.0;     ///< ballast trapezoid bottom along x [m]
  double ballast_top_width = 0.0;        ///< ballast trapezoid top along x [m]
  double ballast_height = 0.0;           ///< ballast layer height [m]
  double embankment_bottom_width = 0.0;  ///< embankment trapezoid bottom along x [m]
  double embankment_top_width = 0.0;     ///< embankment trapezoid top along x [m]
  double embankment_height = 0.0;        ///< embankment height [m]
  double foundation_length = 0.0;        ///< foundation length along x [m]
  double foundation_height = 0.0;        ///< foundation height [m]
};

/// The ballast stones of [ballast]: clump templates (DESIGN.md §3.1) and the
/// poured layer.
struct Ballast {
  int template_count = 0;     ///< distinct clump shapes [-]
  int spheres_per_clump = 0;  ///< target spheres per clump N [-]
  /// Sieve sizes of ballast.gradation [m], ascending (the file gives mm).
  std::vector<double> sieve_sizes;
  /// Fraction passing each sieve [-], non-decreasing in 0..1 (the file gives %).
  std::vector<double> passing;
  double elongation = 0.0;       ///< mean intermediate/long axis ratio b/a [-]
  double flatness = 0.0;         ///< mean short/intermediate axis ratio c/b [-]
  double size_factor = 0.0;      ///< intermediate stone size b per sieve size [-]
  double settle_duration = 0.0;  ///< upper bound of each settling phase of the pour [s]
  double pour_friction = 0.0;    ///< inter-stone friction while pouring [-]
  /// The stones' Young's modulus while pouring [Pa] (a larger step there); 0: the real one.
  double pour_young_modulus = 0.0;
  /// With pour_young_modulus: the soft stones' stiffening time [s]
  /// (granular::BallastPackParams::pour_stiffening_time).
  double pour_stiffening_time = 0.1;
  std::string shoulders;            ///< "held" (frictional side planes) or "free"
  double local_damping = 0.0;       ///< Cundall local damping during pour and settle [-]
  double vibration_duration = 0.0;  ///< vibration compaction before trimming [s]; 0: none
  bool cache = false;               ///< reuse a cached pack when its inputs are unchanged
  std::string material;             ///< material name of the stones (in [materials])
};

/// The FE substructure mesh of [mesh]: generated from [geometry] or imported.
struct TrackMesh {
  std::string source;  ///< "generated", "gmsh" or "abaqus"
  /// The imported mesh file, resolved against the scenario file's folder
  /// (read only when source is not "generated", where the loader requires it).
  std::filesystem::path file;
  int elements_x_side = 0;        ///< generated: foundation columns beside the embankment [-]
  int elements_x_embankment = 0;  ///< generated: columns under and in the embankment [-]
  int elements_y = 0;             ///< generated: elements across the slice [-]
  int elements_z_foundation = 0;  ///< generated: element layers in the foundation [-]
  int elements_z_embankment = 0;  ///< generated: element layers in the embankment [-]
  /// Gauss rule of the hex20 elements: "full" (3x3x3, the reference) or
  /// "reduced" (2x2x2, Abaqus C3D20R); an Abaqus deck's element types agree
  /// with it (build_track_mesh refuses a disagreement).
  std::string integration = "full";
};

/// The rigid sleeper of [sleeper] on the ballast top. Invariants (refused by
/// the loader otherwise): width <= geometry.slice_width, length <=
/// geometry.ballast_top_width.
struct Sleeper {
  double length = 0.0;            ///< footprint along x [m]
  double width = 0.0;             ///< footprint along y [m]
  double height = 0.0;            ///< height [m]
  std::string material;           ///< material name (in [materials])
  double preload_fraction = 0.0;  ///< seating preload over the peak slice load [-]
  bool vertical_only = false;     ///< constrained to vertical translation
};

/// The track section of [section] (issue 21, DESIGN.md §9): `sleepers`
/// sleepers in a row along y at load.train.sleeper_spacing s, under a rail on
/// rail pads, the train's wheels rolling along it. One sleeper (the default) is
/// the slice of DESIGN.md §6, loaded by the load rule. Invariants (refused by
/// the loader otherwise): with sleepers > 1, geometry.slice_width = sleepers x s,
/// sleeper.width < s and load.type = "train".
struct SectionSpec {
  int sleepers = 0;           ///< sleepers N along y [-]; 1: the slice
  int elements_per_span = 0;  ///< rail beam elements between two sleepers [-]
  /// Ballast between the sleepers up to their top (geometry.ballast_height is
  /// then the whole bed's, the sleepers' top at its top).
  bool cribs = false;
  /// Only the half x <= foundation_length / 2, the section's symmetry plane
  /// (half sleepers, half the rail under half the wheels).
  bool half = false;
  /// The extension's ground: "follows" the section's permanent settlement, or "fixed".
  std::string end_ground;
  /// The extension's ballast damping c_b per rail seat of the whole track
  /// [N s/m] (halved on a half section), between its sleepers and the ground.
  double ballast_damping = 0.0;
  /// Rail seats on fixed supports beyond each end [-] (-1 in the file: the
  /// least reaching 3 / beta, resolved by the loader).
  int end_seats = 0;
  /// end_seats was -1 in the file: the model raises it to reach 3 / beta of
  /// the measured extension (end_stiffness = "measured").
  bool end_seats_auto = false;
  /// The extension's support: "measured" on the section's sleepers (a probe
  /// after the seating) or "track_modulus" (load.train.track_modulus).
  std::string end_stiffness;
  double pad_stiffness = 0.0;  ///< rail pad stiffness k_p [N/m]
  double pad_damping = 0.0;    ///< rail pad damping c_p [N s/m]
};

/// The at-rest test of [rest] (DESIGN.md, the bed): every measure below its
/// limit twice in a row `interval` apart.
struct RestTest {
  double kinetic_energy = 0.0;      ///< kinetic energy / (M g d), d the mean stone diameter [-]
  double unbalanced_force = 0.0;    ///< mean |net clump force| / mean |contact force| [-]
  double max_speed = 0.0;           ///< fastest clump speed [m/s]
  double reaction_tolerance = 0.0;  ///< |support reaction - weight - load| / (weight + load) [-]
  double interval = 0.0;            ///< simulated time between the two tests [s]
  bool require = false;             ///< refuse to load a bed that fails the test
};

/// Rayleigh damping of the substructure, [damping]: C = alpha M + beta K0 from
/// a ratio at two frequencies, unless alpha or beta is given.
struct Damping {
  double ratio = 0.0;  ///< damping ratio xi at both frequencies [-]
  /// The two frequencies f1 < f2 where the ratio is met [Hz] (f1 < f2 is checked).
  std::array<double, 2> frequencies{};
  std::optional<double> rayleigh_alpha;  ///< mass-proportional coefficient [1/s], if given
  std::optional<double> rayleigh_beta;   ///< stiffness-proportional coefficient [s], if given
};

/// The observation points of [observation] as written (DESIGN.md §6); the
/// points themselves are Scenario::observation_points.
struct Observation {
  std::vector<double> x;  ///< x positions on the embankment top [m]
  double y = 0.0;         ///< y position [m]; 0: mid-slice
};

}  // namespace trackbed::app
