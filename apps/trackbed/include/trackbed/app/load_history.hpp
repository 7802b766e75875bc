#pragma once
/// \file
/// Load histories on the sleeper (DESIGN.md §6): a train passage through the
/// beam-on-elastic-foundation influence line, a haversine cyclic load, and a
/// CSV time history. All are pure functions of time; force in N, time in s,
/// positive force pushes the sleeper down.

#include <memory>
#include <string>
#include <vector>

namespace trackbed::app {

/// A load history F(t) [N] with a cycle period [s].
class LoadHistory {
 public:
  virtual ~LoadHistory();
  /// Force on the sleeper at time t >= 0 [N].
  [[nodiscard]] virtual double force(double time) const = 0;
  /// Duration of one load cycle [s].
  [[nodiscard]] virtual double period() const = 0;
  /// Short description for logs and summaries.
  [[nodiscard]] virtual std::string describe() const = 0;
};

/// Hetenyi's influence line of a beam on an elastic foundation: the share of
/// a point load at distance x carried at the observation point,
/// eta(x) = exp(-beta |x|) (cos(beta x) + sin(beta |x|)), eta(0) = 1,
/// integral over the whole line = 2 / beta. beta [1/m], x [m].
[[nodiscard]] double hetenyi_influence(double beta, double x);

/// The characteristic wavenumber beta = (k / (4 E I))^(1/4) [1/m] of a rail of
/// bending stiffness EI [N m^2] on a foundation of modulus k [N/m^2].
[[nodiscard]] double beam_wavenumber(double bending_stiffness, double track_modulus);

/// Geometry and speed of a train (defaults: CRH-type cars of 25 m, seven of
/// them: the longest set whose passage fits in the 1/0.36 Hz cycle).
struct TrainSpec {
  double speed = 250.0 / 3.6;   ///< train speed [m/s] (250 km/h)
  int cars = 7;                 ///< number of cars
  double car_length = 25.0;     ///< length of one car over couplers [m]
  double bogie_spacing = 17.5;  ///< distance between the two bogie centres of a car [m]
  double axle_spacing = 2.5;    ///< wheelbase: distance between the two axles of a bogie [m]
  double beta = 1.18;           ///< influence-line wavenumber [1/m] (UIC60 on k = 50 MN/m^2)
  double peak_force = 75.0e3;   ///< largest sleeper force over a cycle [N]
  double frequency = 0.36;      ///< repetition frequency of passages [Hz]
  double lead_distance = 5.0;  ///< distance of the first axle before the sleeper at cycle start [m]
  bool uplift = false;         ///< keep the negative lobes of eta (rail pulling the sleeper up)
};

/// A train passage repeated at `frequency`: every axle gives one peak as it
/// passes over the sleeper; the sleeper's share of each axle load follows the
/// Hetenyi influence line; consecutive passages superpose. The sum is scaled
/// so that the peak of one passage alone is `peak_force` (the slice load of
/// one wheel, DESIGN.md §6). Trains that would overlap on the sleeper (the next
/// train's first axle less than a wheelbase behind the last: an 8-car set of
/// 200 m at 250 km/h takes 2.81 s from first to last axle, 1/0.36 Hz = 2.78 s)
/// are refused.
/// With uplift = false the negative lobes are cut (ballast carries no tension).
class TrainPassageLoad final : public LoadHistory {
 public:
  /// Validates the spec (throws std::invalid_argument naming the bad field) and
  /// finds the peak of the unscaled sum by sampling and golden-section refinement.
  explicit TrainPassageLoad(const TrainSpec& spec);
  [[nodiscard]] double force(double time) const override;
  [[nodiscard]] double period() const override { return 1.0 / spec_.frequency; }
  [[nodiscard]] std::string describe() const override;
  /// Unscaled influence sum of the first passage alone [-] (time t [s]).
  [[nodiscard]] double passage_sum(double time) const;
  /// Unscaled influence sum S(t) = sum over axles and passages of eta (no cut) [-].
  [[nodiscard]] double influence_sum(double time) const;
  /// Distance of each axle behind the train front [m] (4 per car).
  [[nodiscard]] const std::vector<double>& axle_positions() const { return axles_; }
  /// The scale factor peak_force / (peak of one passage's S) [N].
  [[nodiscard]] double scale() const { return scale_; }
  /// Time within a cycle at which one passage's peak occurs [s].
  [[nodiscard]] double peak_time() const { return peak_time_; }

 private:
  TrainSpec spec_;
  std::vector<double> axles_;
  double scale_ = 1.0;
  double peak_time_ = 0.0;
};

/// Haversine cyclic load F(t) = mean - amplitude cos(2 pi f t): starts at its
/// minimum mean - amplitude, peaks at mean + amplitude at t = 1/(2f).
class HaversineLoad final : public LoadHistory {
 public:
  /// amplitude >= 0 [N], mean [N], frequency > 0 [Hz]; throws on bad values.
  HaversineLoad(double amplitude, double mean, double frequency);
  [[nodiscard]] double force(double time) const override;
  [[nodiscard]] double period() const override { return 1.0 / frequency_; }
  [[nodiscard]] std::string describe() const override;

 private:
  double amplitude_, mean_, frequency_;
};

/// What a CSV history does after its last sample.
enum class CsvBeyond { kError, kHold, kRepeat };

/// A tabulated history read from CSV (header line, then `time,force` rows in s
/// and N, time strictly increasing, >= 2 rows), linearly interpolated.
class CsvLoad final : public LoadHistory {
 public:
  /// Reads `path`; throws std::runtime_error with path:line and the fix on bad content.
  /// `time_column`/`force_column` name header columns; `period` <= 0 means the table span.
  CsvLoad(const std::string& path, const std::string& time_column, const std::string& force_column,
          CsvBeyond beyond, double period, double force_scale);
  /// Builds from samples directly (same checks).
  CsvLoad(std::vector<double> time, std::vector<double> force, CsvBeyond beyond, double period);
  [[nodiscard]] double force(double time) const override;
  [[nodiscard]] double period() const override { return period_; }
  [[nodiscard]] std::string describe() const override;
  /// First tabulated time [s].
  [[nodiscard]] double first_time() const { return t_.front(); }
  /// Last tabulated time [s].
  [[nodiscard]] double last_time() const { return t_.back(); }
  /// What force() does outside [first_time(), last_time()].
  [[nodiscard]] CsvBeyond beyond() const { return beyond_; }
  /// The file read (or "table").
  [[nodiscard]] const std::string& source() const { return source_; }

 private:
  void check(const std::string& where);
  std::vector<double> t_, f_;
  CsvBeyond beyond_ = CsvBeyond::kError;
  double period_ = 0.0;
  std::string source_;
};

}  // namespace trackbed::app
