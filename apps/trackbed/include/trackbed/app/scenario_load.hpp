#pragma once
/// \file
/// The [load] section of a scenario, typed: which history loads the sleeper
/// (track) or the loaded face (fem), and the parameters of each kind. The
/// loader (scenario.cpp) fills it from the validated table and builds the
/// LoadHistory (Scenario::load) and the load rule's chain (Scenario::slice_load)
/// from it; the schema (scenario_schema.cpp) holds the keys' units, ranges and
/// defaults.

#include <filesystem>
#include <optional>
#include <string>

namespace trackbed::app {

/// [load.train]: a train passage through the Hetenyi influence line, scaled by
/// the load rule F = n_rs DF P w / s (DESIGN.md, the load rule) or to
/// `peak_force`.
struct TrainParameters {
  double speed = 0.0;                   ///< train speed [m/s] (the file gives km/h)
  int cars = 0;                         ///< cars in the set [-]
  double car_length = 0.0;              ///< car length over couplers [m]
  double bogie_spacing = 0.0;           ///< distance between a car's bogie centres [m]
  double axle_spacing = 0.0;            ///< wheelbase of a bogie [m]
  double rail_bending_stiffness = 0.0;  ///< rail EI [N m^2]
  double track_modulus = 0.0;           ///< support modulus k per rail [N/m^2]
  double wheel_load = 0.0;              ///< dynamic wheel load P [N]
  double distribution_factor = 0.0;     ///< rail seat's share DF [-]; 0: DF = beta s / 2
  double sleeper_spacing = 0.0;         ///< sleeper spacing s [m]
  int rail_seats = 0;                   ///< rail seats n_rs the slice carries [-]
  std::optional<double> peak_force;     ///< explicit peak slice force [N], if given
  double frequency = 0.0;               ///< repetition frequency of passages [Hz]
  double lead_distance = 0.0;           ///< first axle's distance before the sleeper [m]
  bool uplift = false;                  ///< keep the influence line's negative lobes
};

/// [load.haversine]: F = mean - amplitude cos(2 pi f t).
struct HaversineParameters {
  double amplitude = 0.0;  ///< half the peak-to-peak force [N]
  double mean = 0.0;       ///< mean force [N]
  double frequency = 0.0;  ///< frequency f [Hz]
};

/// [load.csv]: a tabulated history, linearly interpolated.
struct CsvParameters {
  std::filesystem::path file;  ///< CSV file, resolved against the scenario file's folder
  std::string time_column;     ///< header name of the time column (values in s)
  std::string force_column;    ///< header name of the force column (values in N)
  std::string beyond;          ///< after the last row: "error", "hold" or "repeat"
  double period = 0.0;         ///< cycle period [s]; 0: the table's span
  double scale = 0.0;          ///< factor applied to the force column [-]
};

/// [load]: the history's kind and the parameters of each. `train` is always
/// filled (its keys all have defaults); `haversine` and `csv` only when their
/// table is given.
struct LoadParameters {
  std::string type;  ///< "train", "haversine", "csv" or "none"
  TrainParameters train;
  std::optional<HaversineParameters> haversine;
  std::optional<CsvParameters> csv;
};

}  // namespace trackbed::app
