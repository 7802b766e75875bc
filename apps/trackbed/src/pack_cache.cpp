// The cache file of a packed bed's layer (pack_cache.hpp).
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

}  // namespace

void write_ballast_pack(core::ByteWriter& w, const granular::BallastPack& pack) {
  w.put<std::uint64_t>(pack.clumps.size());
  for (granular::PackedClump c : pack.clumps) clump_fields(c, Put{w});
  granular::BallastPackReport r = pack.report;  // the visitor takes it by reference
  report_fields(r, Put{w});
}

granular::BallastPack read_ballast_pack(core::ByteReader& r,
                                        const granular::TemplateLibrary& library, double density) {
  granular::BallastPack pack;
  for (const auto& sh : library.shapes) {
    pack.templates.push_back(granular::to_clump_template(sh, density, 0));
    pack.template_sieve.push_back(sh.sieve_size);
  }
  pack.clumps.resize(r.get<std::uint64_t>());
  for (auto& c : pack.clumps) clump_fields(c, Get{r});
  report_fields(pack.report, Get{r});
  return pack;
}

}  // namespace trackbed::app
