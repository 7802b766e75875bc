// The cache file of a packed bed's layer (pack_cache.hpp).
#include "trackbed/app/pack_cache.hpp"

#include <trackbed/granular/clump_template.hpp>

namespace trackbed::app {

void write_ballast_pack(core::ByteWriter& w, const granular::BallastPack& pack) {
  w.put<std::uint64_t>(pack.clumps.size());
  for (const auto& c : pack.clumps) {
    w.put<int>(c.template_id);
    for (int k = 0; k < 3; ++k) w.put<double>(c.position[k]);
    for (int k = 0; k < 4; ++k) w.put<double>(c.orientation.coeffs()[k]);
  }
  const granular::BallastPackReport& r = pack.report;
  w.put(r.clumps);
  w.put(r.spheres);
  w.put(r.mass);
  w.put(r.porosity);
  w.put(r.profile_porosity);
  w.put(r.coordination_number);
  w.put_vector(r.sieve);
  w.put_vector(r.passing);
  w.put_vector(r.target_passing);
  for (int k = 0; k < 3; ++k) w.put<double>(r.floor_reaction[k]);
  w.put(r.weight);
  w.put(r.max_overlap_ratio);
  w.put(r.poured_clumps);
  w.put<std::uint8_t>(r.settled ? 1 : 0);
  const granular::RestMeasures& m = r.rest;
  w.put(m.kinetic_energy_ratio);
  w.put(m.unbalanced_force_ratio);
  w.put(m.max_speed);
  w.put(m.fastest_clump);
  for (int k = 0; k < 3; ++k) w.put<double>(m.fastest_position[k]);
  w.put(m.support_reaction);
  w.put(m.supported_load);
  w.put_string(r.rest_failures);
  w.put_string(r.phases_not_at_rest);
  w.put(r.porosity_before_vibration);
  w.put(r.simulated_time);
  w.put(r.steps);
  w.put(r.time_step);
  w.put(r.pour_time_step);
}

granular::BallastPack read_ballast_pack(core::ByteReader& rd,
                                        const granular::TemplateLibrary& library, double density) {
  granular::BallastPack pack;
  for (const auto& sh : library.shapes) {
    pack.templates.push_back(granular::to_clump_template(sh, density, 0));
    pack.template_sieve.push_back(sh.sieve_size);
  }
  pack.clumps.resize(rd.get<std::uint64_t>());
  for (auto& c : pack.clumps) {
    c.template_id = rd.get<int>();
    // One read per statement: the order of evaluation of arguments is unspecified.
    for (int k = 0; k < 3; ++k) c.position[k] = rd.get<double>();
    for (int k = 0; k < 4; ++k) c.orientation.coeffs()[k] = rd.get<double>();
  }
  granular::BallastPackReport& r = pack.report;
  r.clumps = rd.get<int>();
  r.spheres = rd.get<int>();
  r.mass = rd.get<double>();
  r.porosity = rd.get<double>();
  r.profile_porosity = rd.get<double>();
  r.coordination_number = rd.get<double>();
  r.sieve = rd.get_vector<double>();
  r.passing = rd.get_vector<double>();
  r.target_passing = rd.get_vector<double>();
  for (int k = 0; k < 3; ++k) r.floor_reaction[k] = rd.get<double>();
  r.weight = rd.get<double>();
  r.max_overlap_ratio = rd.get<double>();
  r.poured_clumps = rd.get<int>();
  r.settled = rd.get<std::uint8_t>() != 0;
  granular::RestMeasures& m = r.rest;
  m.kinetic_energy_ratio = rd.get<double>();
  m.unbalanced_force_ratio = rd.get<double>();
  m.max_speed = rd.get<double>();
  m.fastest_clump = rd.get<int>();
  for (int k = 0; k < 3; ++k) m.fastest_position[k] = rd.get<double>();
  m.support_reaction = rd.get<double>();
  m.supported_load = rd.get<double>();
  r.rest_failures = rd.get_string();
  r.phases_not_at_rest = rd.get_string();
  r.porosity_before_vibration = rd.get<double>();
  r.simulated_time = rd.get<double>();
  r.steps = rd.get<std::int64_t>();
  r.time_step = rd.get<double>();
  r.pour_time_step = rd.get<double>();
  return pack;
}

}  // namespace trackbed::app
