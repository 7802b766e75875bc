#pragma once
/// \file
/// `trackbed check` beyond the schema: what `run` would refuse (or silently
/// ignore) found before the run, every problem at once. It reads the mesh and
/// the load files and builds what is cheap to build (the FE model's geometry,
/// the observation points' elements), not the pour.

#include "trackbed/app/scenario.hpp"

#include <string>
#include <vector>

namespace trackbed::app {

/// What check_scenario() found.
struct CheckReport {
  /// What `run` would refuse: an observation point outside the FE mesh, an
  /// imported mesh without the face set the model needs or with an inverted
  /// hex20 (named by its id in the file), a CSV load history shorter than the
  /// run with load.csv.beyond = "error", a DEM time step above the stable
  /// bound of eq. (7).
  std::vector<SchemaIssue> errors;
  /// What runs but is likely wrong: a key that does nothing for this kind of
  /// scenario, a DEM time step above alpha t_max.
  std::vector<SchemaIssue> warnings;
};

/// The checks of `trackbed check` (and of `run` before it starts) on a
/// scenario that passed load_scenario(). Never throws for bad input: every
/// problem is an entry of the report, located at the key that fixes it.
[[nodiscard]] CheckReport check_scenario(const Scenario& scenario);

/// The report's warnings as lines "warning: file:line:column: key 'k': message".
[[nodiscard]] std::string format_warnings(const CheckReport& report);

}  // namespace trackbed::app
