// The cache files of a track section's pour (pack_cache.hpp).
#include "trackbed/app/pack_cache.hpp"

#include <trackbed/granular/clump_template.hpp>

#include <string>
#include <vector>

namespace trackbed::app {

namespace {

// Every field of a clump and of a report, in the file's order, handed to `f`:
// the writer and the reader walk the same list, so they cannot disagree.
template <class F>
void clump_fields(granular::PackedClump& c, F&& f) {
  f(c.template_id);
  for (int k = 0; k < 3; ++k) f(c.position[k]);
  for (int k = 0; k < 4; ++k) f(c.orientation.coeffs()[k]);
}

template <class F>
void report_fields(granular::BallastPackReport& r, F&& f) {
  f(r.clumps);
  f(r.spheres);
  f(r.mass);
  f(r.porosity);
  f(r.profile_porosity);
  f(r.coordination_number);
  f(r.sieve);
  f(r.passing);
  f(r.target_passing);
  for (int k = 0; k < 3; ++k) f(r.floor_reaction[k]);
  f(r.weight);
  f(r.max_overlap_ratio);
  f(r.poured_clumps);
  f(r.settled);
  granular::RestMeasures& m = r.rest;
  f(m.kinetic_energy_ratio);
  f(m.unbalanced_force_ratio);
  f(m.max_speed);
  f(m.fastest_clump);
  for (int k = 0; k < 3; ++k) f(m.fastest_position[k]);
  f(m.support_reaction);
  f(m.supported_load);
  f(r.rest_failures);
  f(r.phases_not_at_rest);
  f(r.porosity_before_vibration);
  f(r.simulated_time);
  f(r.steps);
  f(r.time_step);
  f(r.pour_time_step);
}

struct Put {
  core::ByteWriter& w;
  void operator()(const std::string& s) const { w.put_string(s); }
  void operator()(const std::vector<double>& v) const { w.put_vector(v); }
  void operator()(bool b) const { w.put<std::uint8_t>(b ? 1 : 0); }
  template <class T>
  void operator()(const T& v) const {
    w.put(v);
  }
};

struct Get {
  core::ByteReader& r;
  void operator()(std::string& s) const { s = r.get_string(); }
  void operator()(std::vector<double>& v) const { v = r.get_vector<double>(); }
  void operator()(bool& b) const { b = r.get<std::uint8_t>() != 0; }
  template <class T>
  void operator()(T& v) const {
    v = r.get<T>();
  }
};

// A CribPour's fields past its clumps and report, in the file's order.
template <class F>
void crib_pour_fields(granular::CribPour& p, F&& f) {
  granular::CribBed& b = p.bed;
  report_fields(b.layer, f);
  f(b.crib_poured);
  f(b.crib_porosity);
  f(b.layer_porosity);
  f(p.top);
  f(p.time_step);
  f(p.crib_sought);
  f(p.sleeper_volume);
}

std::vector<granular::ClumpTemplate> library_templates(const granular::TemplateLibrary& library,
                                                       double density, std::vector<double>& sieve) {
  std::vector<granular::ClumpTemplate> out;
  for (const auto& sh : library.shapes) {
    out.push_back(granular::to_clump_template(sh, density, 0));
    sieve.push_back(sh.sieve_size);
  }
  return out;
}

void write_clumps_and_report(core::ByteWriter& w, const std::vector<granular::PackedClump>& clumps,
                             const granular::BallastPackReport& report) {
  w.put<std::uint64_t>(clumps.size());
  for (granular::PackedClump c : clumps) clump_fields(c, Put{w});
  granular::BallastPackReport r = report;  // the visitor takes it by reference
  report_fields(r, Put{w});
}

}  // namespace

void write_ballast_pack(core::ByteWriter& w, const granular::BallastPack& pack) {
  write_clumps_and_report(w, pack.clumps, pack.report);
}

granular::BallastPack read_ballast_pack(core::ByteReader& r,
                                        const granular::TemplateLibrary& library, double density) {
  granular::BallastPack pack;
  pack.templates = library_templates(library, density, pack.template_sieve);
  pack.clumps.resize(r.get<std::uint64_t>());
  for (auto& c : pack.clumps) clump_fields(c, Get{r});
  report_fields(pack.report, Get{r});
  return pack;
}

void write_crib_pour(core::ByteWriter& w, const granular::CribPour& pour) {
  write_clumps_and_report(w, pour.bed.clumps, pour.bed.report);
  w.put<std::uint64_t>(pour.bed.sleeper_centres.size());
  for (const auto& c : pour.bed.sleeper_centres)
    for (int k = 0; k < 3; ++k) w.put<double>(c[k]);
  granular::CribPour p = pour;  // the visitor takes it by reference
  crib_pour_fields(p, Put{w});
}

granular::CribPour read_crib_pour(core::ByteReader& r, const granular::TemplateLibrary& library,
                                  double density) {
  granular::BallastPack pack = read_ballast_pack(r, library, density);
  granular::CribPour p;
  p.bed.templates = std::move(pack.templates);
  p.bed.template_sieve = std::move(pack.template_sieve);
  p.bed.clumps = std::move(pack.clumps);
  p.bed.report = std::move(pack.report);
  p.bed.sleeper_centres.resize(r.get<std::uint64_t>());
  for (auto& c : p.bed.sleeper_centres)
    for (int k = 0; k < 3; ++k) c[k] = r.get<double>();
  crib_pour_fields(p, Get{r});
  return p;
}

}  // namespace trackbed::app
