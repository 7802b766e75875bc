#pragma once
/// \file
/// The scenario file: its schema (every key with unit, range and default;
/// rendered into scenarios/README.md), loading and validation, and the typed
/// view the stages read. Kinds: "track" (the reference model of DESIGN.md §6),
/// "dem" (DEM-only from primitives), "fem" (FEM-only from primitives).

#include "trackbed/app/load_history.hpp"
#include "trackbed/app/load_rule.hpp"
#include "trackbed/app/schema.hpp"

#include <toml++/toml.h>
#include <Eigen/Core>

#include <array>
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
  std::string name;             ///< key in [materials]
  double density = 0.0;         ///< mass density [kg/m^3] (unit_weight / g if given so)
  double young_modulus = 0.0;   ///< [Pa]
  double poisson_ratio = 0.0;   ///< [-]
  double friction = 0.5;        ///< Coulomb friction coefficient [-]
  double restitution = 0.5;     ///< restitution coefficient at the reference speed [-]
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
  int cycles = 1;                ///< number of load cycles
  double dem_dt_factor = 0.2;    ///< alpha of eq. (8): dt = alpha t_max
  int fe_dem_ratio = 40;         ///< DEM steps per FE step (DESIGN.md §5)
  double duration = 0.0;         ///< total simulated time of the loaded stage [s] (cycles x period)
  double settle_duration = 0.0;  ///< gravity settling before loading [s]
  double seat_duration = 0.0;    ///< upper bound of the sleeper's seating under the preload [s]
};

/// Outputs of [output].
struct OutputControl {
  double csv_interval = 1e-3;           ///< time-series row interval [s]
  double vtk_interval = 0.0;            ///< ParaView frame interval [s]; 0: at cycle extremes only
  std::vector<std::string> vtk_fields;  ///< particle fields written
  double force_threshold = 0.0;         ///< force chains: contacts below this force are omitted [N]
  double checkpoint_interval = 300.0;   ///< wall-clock seconds between checkpoints
  bool force_chains = true;             ///< write force-chain .vtp files
  bool figures = true;                  ///< run tools/plot_results.py at the end
};

/// A validated scenario: the filled-in TOML table plus typed views.
struct Scenario {
  std::filesystem::path file;               ///< the scenario file
  toml::table table;                        ///< validated, defaults filled in
  std::string name;                         ///< [scenario].name
  std::string kind;                         ///< "track", "dem" or "fem"
  std::uint64_t seed = 1;                   ///< random seed
  std::vector<Material> materials;          ///< [materials.*], in file order
  TimeControl time;                         ///< [time]
  OutputControl output;                     ///< [output]
  std::shared_ptr<const LoadHistory> load;  ///< null when load.type = "none"
  std::string load_type;                    ///< "train", "haversine", "csv" or "none"
  /// The load rule's chain (load.type = "train"): wheel load -> slice load.
  std::optional<SliceLoad> slice_load;
  /// Observation points of the track model [m]: 6 on the embankment top, then 6 on the foundation
  /// top.
  std::vector<Eigen::Vector3d> observation_points;

  /// The material named `name`; throws ScenarioError (located at [materials]) if absent.
  [[nodiscard]] const Material& material(const std::string& name) const;
  /// A number from the validated table at a dotted path ("geometry.slice_width").
  [[nodiscard]] double number(const std::string& dotted) const;
  /// An integer from the validated table.
  [[nodiscard]] std::int64_t integer(const std::string& dotted) const;
  /// A string from the validated table.
  [[nodiscard]] std::string string(const std::string& dotted) const;
  /// A boolean from the validated table.
  [[nodiscard]] bool boolean(const std::string& dotted) const;
  /// A path from the table, resolved relative to the scenario file's folder.
  [[nodiscard]] std::filesystem::path path(const std::string& dotted) const;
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
