#include "trackbed/app/load_history.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace trackbed::app {

LoadHistory::~LoadHistory() = default;

double hetenyi_influence(double beta, double x) {
  const double bx = beta * std::abs(x);
  return std::exp(-bx) * (std::cos(bx) + std::sin(bx));
}

double beam_wavenumber(double bending_stiffness, double track_modulus) {
  if (!(bending_stiffness > 0.0) || !(track_modulus > 0.0)) {
    throw std::invalid_argument(fmt::format(
        "beam_wavenumber: rail bending stiffness ({} N m^2) and track modulus ({} N/m^2) must be "
        "> 0",
        bending_stiffness, track_modulus));
  }
  return std::pow(track_modulus / (4.0 * bending_stiffness), 0.25);
}

namespace {
// Beyond beta |x| = 40 the influence is below 1e-17 of the peak: terms are skipped.
constexpr double kInfluenceCutoff = 40.0;

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("train passage load: " + what);
}
}  // namespace

TrainPassageLoad::TrainPassageLoad(const TrainSpec& spec) : spec_(spec) {
  require(spec.speed > 0.0, fmt::format("speed = {} m/s must be > 0", spec.speed));
  require(spec.cars >= 1, fmt::format("cars = {} must be >= 1", spec.cars));
  require(spec.car_length > 0.0, "car_length must be > 0");
  require(spec.axle_spacing > 0.0, "axle_spacing must be > 0");
  require(spec.bogie_spacing >= spec.axle_spacing,
          fmt::format("bogie_spacing = {} m must be >= axle_spacing = {} m (bogies would overlap)",
                      spec.bogie_spacing, spec.axle_spacing));
  require(spec.bogie_spacing + spec.axle_spacing <= spec.car_length,
          fmt::format("bogie_spacing + axle_spacing = {} m must fit in car_length = {} m",
                      spec.bogie_spacing + spec.axle_spacing, spec.car_length));
  require(spec.beta > 0.0, "beta must be > 0");
  require(spec.peak_force > 0.0, "peak_force must be > 0");
  require(spec.frequency > 0.0, "frequency must be > 0");
  require(spec.lead_distance >= 0.0, "lead_distance must be >= 0");
  const double l = spec.car_length, b = spec.bogie_spacing, a = spec.axle_spacing;
  for (int c = 0; c < spec.cars; ++c) {
    const double o = c * l;
    for (double d : {(l - b - a) / 2, (l - b + a) / 2, (l + b - a) / 2, (l + b + a) / 2}) {
      axles_.push_back(o + d);
    }
  }
  // Consecutive trains must not overlap on the sleeper: the slice load rule is
  // that of one wheel (DESIGN.md §6), and two trains meeting would double it.
  const double T = period();
  const double span = axles_.back() - axles_.front();
  const double gap = spec.speed * T - span;
  if (gap < spec.axle_spacing * (1.0 - 1e-9)) {  // (rounding of v / f)
    // n cars span (n - 1) l + b + a; the next train may come a wheelbase after.
    const double cars_fit = (spec.speed * T - 2.0 * a - b) / l + 1.0;
    throw std::invalid_argument(fmt::format(
        "train passage load: {} cars at {:.1f} km/h take {:.3f} s from the first axle to the "
        "last, but passages repeat every {:.3f} s (frequency {} Hz): consecutive trains would "
        "overlap on the sleeper (the next train's first axle {:.2f} m behind the last, less than "
        "the wheelbase {} m). Use cars = {} or fewer, or a frequency of at most {:.4f} Hz",
        spec.cars, spec.speed * 3.6, span / spec.speed, T, spec.frequency, gap, spec.axle_spacing,
        std::max(0, static_cast<int>(std::floor(cars_fit + 1e-9))),
        spec.speed / (span + spec.axle_spacing)));
  }
  // Peak of one passage alone (the wheel-load rule's peak; with the gap above,
  // the neighbouring passages change it by less than exp(-beta * wheelbase)):
  // dense sampling, then golden-section refinement around the best local maxima.
  const double t_end = (spec.lead_distance + span + 5.0 / spec.beta) / spec.speed;
  const auto one = [this](double t) { return passage_sum(t); };
  // At least 50 samples per shortest peak width (1/(beta v)).
  const int n = std::max(2000, static_cast<int>(std::ceil(50.0 * t_end * spec.beta * spec.speed)));
  const double h = t_end / n;
  std::vector<std::pair<double, double>> maxima;
  double prev2 = one(-h), prev1 = one(0.0);
  for (int i = 1; i <= n + 1; ++i) {
    const double cur = one(i * h);
    if (prev1 >= prev2 && prev1 >= cur) maxima.emplace_back(prev1, (i - 1) * h);
    prev2 = prev1;
    prev1 = cur;
  }
  std::sort(maxima.begin(), maxima.end(), [](auto& x, auto& y) { return x.first > y.first; });
  double best = -1.0, best_t = 0.0;
  const double gr = (std::sqrt(5.0) - 1.0) / 2.0;
  for (std::size_t m = 0; m < std::min<std::size_t>(maxima.size(), 8); ++m) {
    double lo = maxima[m].second - h, hi = maxima[m].second + h;
    double x1 = hi - gr * (hi - lo), x2 = lo + gr * (hi - lo);
    double f1 = one(x1), f2 = one(x2);
    for (int it = 0; it < 80; ++it) {
      if (f1 > f2) {
        hi = x2;
        x2 = x1;
        f2 = f1;
        x1 = hi - gr * (hi - lo);
        f1 = one(x1);
      } else {
        lo = x1;
        x1 = x2;
        f1 = f2;
        x2 = lo + gr * (hi - lo);
        f2 = one(x2);
      }
    }
    const double tm = 0.5 * (lo + hi);
    const double fm = one(tm);
    if (fm > best) {
      best = fm;
      best_t = tm;
    }
  }
  scale_ = spec.peak_force / best;
  peak_time_ = std::fmod(best_t, T);
}

double TrainPassageLoad::passage_sum(double time) const {
  const double reach = kInfluenceCutoff / spec_.beta;
  const double front = spec_.speed * time - spec_.lead_distance + axles_.front();
  double s = 0.0;
  for (double d : axles_) {
    const double x = front - d;  // axle position relative to the sleeper
    if (std::abs(x) <= reach) s += hetenyi_influence(spec_.beta, x);
  }
  return s;
}

double TrainPassageLoad::influence_sum(double time) const {
  if (time < 0.0) return 0.0;
  const double T = period();
  const double v = spec_.speed;
  const double reach = kInfluenceCutoff / spec_.beta;
  const int k_now = static_cast<int>(std::floor(time / T));
  double s = 0.0;
  // Passage k starts at k T with its first axle lead_distance before the
  // sleeper; the trains of later cycles already act while they approach.
  auto add_passage = [&](int k) {
    const double front = v * (time - k * T) - spec_.lead_distance + axles_.front();
    for (double d : axles_) {
      const double x = front - d;  // axle position relative to the sleeper
      if (std::abs(x) <= reach) s += hetenyi_influence(spec_.beta, x);
    }
    return front;
  };
  for (int k = k_now; k >= 0; --k) {
    const double front = add_passage(k);
    if (front - axles_.back() > reach) break;  // this and all earlier passages have gone
  }
  for (int k = k_now + 1;; ++k) {
    if (v * (time - k * T) - spec_.lead_distance < -reach) break;  // not yet within reach
    add_passage(k);
  }
  return s;
}

double TrainPassageLoad::force(double time) const {
  const double s = influence_sum(time);
  return scale_ * (spec_.uplift ? s : std::max(s, 0.0));
}

std::string TrainPassageLoad::describe() const {
  return fmt::format(
      "train passage: {} cars x {} m, bogie centres {} m, wheelbase {} m, {} axles, {:.1f} km/h, "
      "beta {:.3f} 1/m, peak {:.1f} kN, repeated at {} Hz",
      spec_.cars, spec_.car_length, spec_.bogie_spacing, spec_.axle_spacing, axles_.size(),
      spec_.speed * 3.6, spec_.beta, spec_.peak_force / 1e3, spec_.frequency);
}

HaversineLoad::HaversineLoad(double amplitude, double mean, double frequency)
    : amplitude_(amplitude), mean_(mean), frequency_(frequency) {
  if (!(amplitude >= 0.0) || !std::isfinite(amplitude)) {
    throw std::invalid_argument(
        fmt::format("haversine load: amplitude = {} N must be >= 0", amplitude));
  }
  if (!std::isfinite(mean)) throw std::invalid_argument("haversine load: mean must be finite");
  if (!(frequency > 0.0) || !std::isfinite(frequency)) {
    throw std::invalid_argument(
        fmt::format("haversine load: frequency = {} Hz must be > 0", frequency));
  }
}

double HaversineLoad::force(double time) const {
  return mean_ - amplitude_ * std::cos(2.0 * std::numbers::pi * frequency_ * time);
}

std::string HaversineLoad::describe() const {
  return fmt::format("haversine: mean {:.1f} kN, amplitude {:.1f} kN, {} Hz", mean_ / 1e3,
                     amplitude_ / 1e3, frequency_);
}

namespace {
std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  out.push_back(cur);
  for (auto& s : out) {
    const auto b = s.find_first_not_of(" \t");
    const auto e = s.find_last_not_of(" \t");
    s = b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
  }
  return out;
}
}  // namespace

CsvLoad::CsvLoad(const std::string& path, const std::string& time_column,
                 const std::string& force_column, CsvBeyond beyond, double period,
                 double force_scale)
    : beyond_(beyond), period_(period), source_(path) {
  std::ifstream in(path);
  if (!in) {
    throw std::runtime_error(fmt::format(
        "CSV load history '{}': cannot open the file; check load.csv.file (a path relative to the "
        "scenario file)",
        path));
  }
  std::string line;
  int lineno = 0;
  int tc = -1, fc = -1;
  std::size_t ncols = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
    const auto cols = split_csv(line);
    if (tc < 0) {
      for (std::size_t i = 0; i < cols.size(); ++i) {
        if (cols[i] == time_column) tc = static_cast<int>(i);
        if (cols[i] == force_column) fc = static_cast<int>(i);
      }
      if (tc < 0 || fc < 0) {
        throw std::runtime_error(fmt::format(
            "{}:{}: header must name the columns '{}' (time, s) and '{}' (force, N); found '{}'. "
            "Fix the header or set load.csv.time_column / force_column",
            path, lineno, time_column, force_column, line));
      }
      ncols = cols.size();
      continue;
    }
    if (cols.size() != ncols) {
      throw std::runtime_error(fmt::format("{}:{}: row has {} columns, the header has {}", path,
                                           lineno, cols.size(), ncols));
    }
    double val[2] = {0, 0};
    const int which[2] = {tc, fc};
    for (int k = 0; k < 2; ++k) {
      const std::string& s = cols[static_cast<std::size_t>(which[k])];
      const auto r = std::from_chars(s.data(), s.data() + s.size(), val[k]);
      if (r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(val[k])) {
        throw std::runtime_error(fmt::format("{}:{}: column '{}': '{}' is not a finite number",
                                             path, lineno, k == 0 ? time_column : force_column, s));
      }
    }
    t_.push_back(val[0]);
    f_.push_back(val[1] * force_scale);
  }
  if (tc < 0) throw std::runtime_error(fmt::format("{}: the file is empty (no header)", path));
  check(path);
}

CsvLoad::CsvLoad(std::vector<double> time, std::vector<double> force, CsvBeyond beyond,
                 double period)
    : t_(std::move(time)),
      f_(std::move(force)),
      beyond_(beyond),
      period_(period),
      source_("table") {
  if (t_.size() != f_.size()) {
    throw std::invalid_argument("CSV load history: time and force have different lengths");
  }
  check(source_);
}

void CsvLoad::check(const std::string& where) {
  if (t_.size() < 2) {
    throw std::runtime_error(fmt::format(
        "{}: a load history needs at least 2 rows (time, force); found {}", where, t_.size()));
  }
  for (std::size_t i = 1; i < t_.size(); ++i) {
    if (!(t_[i] > t_[i - 1])) {
      throw std::runtime_error(
          fmt::format("{}: time must increase strictly; row {} has t = {} s after t = {} s", where,
                      i + 1, t_[i], t_[i - 1]));
    }
  }
  if (t_.front() < 0.0) {
    throw std::runtime_error(fmt::format("{}: the first time {} s is negative", where, t_.front()));
  }
  if (period_ <= 0.0) period_ = t_.back() - t_.front();
}

double CsvLoad::force(double time) const {
  double t = time;
  if (beyond_ == CsvBeyond::kRepeat) {
    const double span = t_.back() - t_.front();
    t = t_.front() + std::fmod(std::max(0.0, time - t_.front()), span);
  } else if (t < t_.front() || t > t_.back()) {
    if (beyond_ == CsvBeyond::kHold) {
      return t < t_.front() ? f_.front() : f_.back();
    }
    throw std::runtime_error(
        fmt::format("CSV load history '{}' covers {} .. {} s but the run asks for t = {} s; set "
                    "load.csv.beyond = \"hold\" or \"repeat\", or run fewer cycles",
                    source_, t_.front(), t_.back(), time));
  }
  const auto it = std::upper_bound(t_.begin(), t_.end(), t);
  if (it == t_.end()) return f_.back();
  if (it == t_.begin()) return f_.front();
  const std::size_t i = static_cast<std::size_t>(it - t_.begin());
  const double w = (t - t_[i - 1]) / (t_[i] - t_[i - 1]);
  return f_[i - 1] + w * (f_[i] - f_[i - 1]);
}

std::string CsvLoad::describe() const {
  return fmt::format("CSV history '{}': {} samples over {} .. {} s, cycle {} s", source_, t_.size(),
                     t_.front(), t_.back(), period_);
}

}  // namespace trackbed::app
