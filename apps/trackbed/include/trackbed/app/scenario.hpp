#pragma once
/// \file
/// The scenario file: its schema (every key with unit, range and default;
/// rendered into scenarios/README.md), loading and validation, and the typed
/// sections the stages read (scenario_track.hpp, scenario_load.hpp,
/// scenario_dem.hpp, scenario_fem.hpp). Kinds: "track" (the reference model of DESIGN.md §6),
/// "dem" (DEM-only from primitives), "fem" (FEM-only from primitives).

#include "trackbed/app/load_history.hpp"
#include "trackbed/app/load_rule.hpp"
#include "trackbed/app/scenario_dem.hpp"
#include "trackbed/app/scenario_fem.hpp"
#include "trackbed/app/scenario_load.hpp"
#include "trackbed/app/scenario_track.hpp"
#include "trackbed/app/schema.hpp"

#include <toml++/toml.h>
#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace trackbed::app {

/// The root layout of a scenario file.
[[nodiscard]] const TableSpec& scenario_schema();

/// One material of [materials.<name>].
struct Material {
  std::string name;            ///< key in [materials]
  double density = 0.0;        ///< mass density [kg/m^3] (unit_weight / g if given so)
  double young_modulus = 0.0;  ///< [Pa], > 0 (0 if rigid: not given)
  double poisson_ratio = 0.0;  ///< [-] (0 if rigid: not given)
  /// A rigid DEM wall (E = +infinity, granular::Material::rigid); only walls use it
  /// (dem.plane, the track's sleeper), never spheres, stones or FE blocks.
  bool rigid = false;
  double friction = 0.5;     ///< Coulomb friction coefficient [-]
  double restitution = 0.5;  ///< restitution coefficient at the reference speed [-]
  /// Normal impact speed [m/s] at which `restitution` holds (> 0); 0: not given, the
  /// engine's granular::ContactModel::reference_impact_speed.
  double reference_impact_speed = 0.0;
  std::string contact_law;      ///< "hertz_mindlin" or "linear"
  double normal_stiffness = 0;  ///< linear law kn [N/m]
  double shear_stiffness = 0;   ///< linear law ks [N/m]
  std::string model;            ///< FE constitutive model: "elastic" or "drucker_prager"
  double cohesion = 0.0;        ///< Drucker–Prager cohesion c [Pa]
  double friction_angle = 0.0;  ///< Drucker–Prager phi [rad]
  double dilation_angle = 0.0;  ///< Drucker–Prager psi [rad]
};

/// Time control of [time].
struct TimeControl {
  int cycles = 0;                ///< number of load cycles [-]
  double dem_dt_factor = 0.0;    ///< alpha of eq. (8): dt = alpha t_max [-]
  int fe_dem_ratio = 0;          ///< DEM steps per FE step (DESIGN.md §5) [-]; 0: automatic
  std::string face_motion;       ///< how DEM sub-steps see the FE face: "extrapolated" or "held"
  double dt = 0.0;               ///< time.dt: the DEM-only model's step, the FEM-only's [s]
  double given_duration = 0.0;   ///< time.duration as written [s]; 0: cycles x period
  double duration = 0.0;         ///< total simulated time of the loaded stage [s] (cycles x period)
  double settle_duration = 0.0;  ///< gravity settling before loading [s]
  double seat_duration = 0.0;    ///< upper bound of the sleeper's seating under the preload [s]
  /// Track: relative residual tolerance of the FE step's Newton iteration [-]
  /// (track_newton_options; the energy tolerance is its square).
  double newton_tolerance = 0.0;
};

/// Outputs of [output].
struct OutputControl {
  double csv_interval = 0.0;            ///< time-series row interval [s]
  double vtk_interval = 0.0;            ///< ParaView frame interval [s]; 0: at cycle extremes only
  std::vector<std::string> vtk_fields;  ///< particle fields written
  double force_threshold = 0.0;         ///< force chains: contacts below this force are omitted [N]
  /// The plastic zone holds the Gauss points whose accumulated equivalent
  /// plastic strain exceeds this [-] (DESIGN.md §6, the outputs).
  double plastic_strain_threshold = 0.0;
  double checkpoint_interval = 0.0;  ///< wall-clock seconds between checkpoints [s]
  bool force_chains = false;         ///< write force-chain .vtp files
  bool figures = false;              ///< run tools/plot_results.py at the end
};

/// FE boundary conditions of [boundary] (DESIGN.md §4), for the track and the
/// FEM-only models: each "free", "roller" (fixed along its normal) or "fixed".
struct BoundaryConditions {
  std::string x_faces;  ///< the x = const faces
  std::string y_faces;  ///< the y = const faces
  std::string bottom;   ///< the z = 0 face ("roller" or "fixed")
};

/// A validated scenario: the filled-in TOML table (kept for the source
/// locations of messages) and its typed sections, filled once by the loader.
/// The model code reads the typed sections only.
struct Scenario {
  std::filesystem::path file;               ///< the scenario file
  toml::table table;                        ///< validated, defaults filled in
  std::string name;                         ///< [scenario].name
  std::string kind;                         ///< "track", "dem" or "fem"
  std::uint64_t seed = 1;                   ///< random seed
  std::vector<Material> materials;          ///< [materials.*], in file order
  TimeControl time;                         ///< [time]
  OutputControl output;                     ///< [output]
  LoadParameters load_parameters;           ///< [load] as written
  std::shared_ptr<const LoadHistory> load;  ///< the history of [load]; null when type = "none"
  /// The load rule's chain (load.type = "train"): wheel load -> slice load.
  std::optional<SliceLoad> slice_load;
  Geometry geometry;                 ///< [geometry] (track)
  Ballast ballast;                   ///< [ballast] (track)
  TrackMesh mesh;                    ///< [mesh] (track)
  BoundaryConditions boundary;       ///< [boundary] (track, fem)
  Sleeper sleeper;                   ///< [sleeper] (track)
  SectionSpec section;               ///< [section] (track)
  RestTest rest;                     ///< [rest] (track)
  Damping damping;                   ///< [damping] (track)
  Observation observation;           ///< [observation] as written (track)
  DemPrimitives dem;                 ///< [dem] (dem)
  std::optional<FemPrimitives> fem;  ///< [fem], when given (always for kind "fem")
  /// Observation points of the track model [m]: 6 on the embankment top, then 6 on the foundation
  /// top.
  std::vector<Eigen::Vector3d> observation_points;

  /// The material named `name`; throws ScenarioError (located at [materials]) if absent.
  [[nodiscard]] const Material& material(const std::string& name) const;
};

/// Parses and validates a scenario file; throws ScenarioError listing every
/// refused item (file:line:column, key, what is allowed). TOML syntax errors
/// are reported the same way.
[[nodiscard]] Scenario load_scenario(const std::filesystem::path& file);

/// Same from a string (file name used in messages only).
[[nodiscard]] Scenario parse_scenario(std::string_view text, const std::filesystem::path& file);

/// The Markdown reference of every key (scenarios/README.md is this text).
[[nodiscard]] std::string scenario_reference_markdown();

}  // namespace trackbed::app
