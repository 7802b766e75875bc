// The track model's substructure: FE mesh and materials, Rayleigh damping, Newmark set-up.
#include "fe_material.hpp"
#include "model_track.hpp"
#include "trackbed/app/track_mesh.hpp"
#include "trackbed/app/track_newton.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <trackbed/continuum/static_solver.hpp>

#include <algorithm>
#include <numbers>

namespace trackbed::app::detail {

void TrackSimulation::build_fe(ProgressLine&) {
  c::Mesh mesh = build_track_mesh(s_);
  std::vector<c::Region> regions(mesh.block_names.size());
  for (std::size_t b = 0; b < mesh.block_names.size(); ++b) {
    const Material& m = s_.material(mesh.block_names[b]);
    regions[b] = c::Region{fe_material(m), m.density};
  }
  c::ModelOptions mo;
  mo.integration = track_integration(s_);
  model_ = std::make_unique<c::Model>(std::move(mesh), regions, mo);
  apply_boundary_conditions(s_.boundary, *model_, "bottom");
  gravity_ = c::geostatic_initialize(*model_, Eigen::Vector3d(0, 0, -kG), 2);
  geo_szz_.clear();
  for (const auto& p : model_->material_points()) geo_szz_.push_back(p.stress[2]);
  ref_szz_ = geo_szz_;
  gauss_xyz_ = model_->gauss_point_positions();
  gauss_volume_ = model_->gauss_point_volumes();  // weight x |J|: the plastic-zone volume
  const Geometry& geo = s_.geometry;
  mid_y_ = 0.5 * geo.slice_width;
  gauss_band_ = 0.5 * geo.slice_width;
  emb_block_ = static_cast<int>(std::find(model_->mesh().block_names.begin(),
                                          model_->mesh().block_names.end(), "embankment") -
                                model_->mesh().block_names.begin());
  emb_top_z_ = geo.foundation_height + geo.embankment_height;
  section_ = {geo.foundation_length, geo.foundation_height, geo.embankment_bottom_width,
              geo.embankment_top_width, geo.embankment_height};
  c::DynamicOptions opt;
  opt.newton = track_newton_options(s_.time);
  // The DEM window's average force acts over the whole FE step (impulse
  // preserving, DESIGN.md §5); with the end-of-step sampling the coupling
  // would pass 2 F_avg - f_n, whose values alternate about F_avg and bias any
  // sampled reaction.
  opt.extra_force_sampling = c::ExtraForceSampling::HeldConstant;
  opt.damping = rayleigh_damping();
  newmark_ = std::make_unique<c::Newmark>(*model_, opt);
  const Eigen::VectorXd fg = gravity_;
  newmark_->set_load([fg](double, Eigen::VectorXd& f) { f += fg; });
  newmark_->initialize(0.0);
  // Every FE surface a stone can reach is a DEM boundary: with held shoulders
  // the embankment top alone (the side walls close the bed), with free ones
  // also the embankment slopes and the foundation top.
  const std::string support = held_shoulders() ? "embankment_top" : "ballast_support";
  if (!model_->mesh().face_sets.contains(support)) {
    throw std::invalid_argument(fmt::format(
        "the FE mesh has no face set '{}', which ballast.shoulders = \"{}\" needs as the DEM "
        "boundary under the ballast; add it to the mesh (a *SURFACE of the top faces{}) or use "
        "mesh.source = \"generated\"",
        support, s_.ballast.shoulders,
        held_shoulders() ? "" : ", the embankment slopes and the foundation top"));
  }
  support_set_ = support;
  for (const auto& p : s_.observation_points) {
    const auto loc = model_->locate(p);
    if (!loc) {
      throw std::invalid_argument(fmt::format(
          "observation point ({}, {}, {}) m lies outside the FE mesh; fix [observation]", p.x(),
          p.y(), p.z()));
    }
    obs_.push_back({loc->first, loc->second});
  }
  if (is_section()) locate_grid();
  spdlog::info(
      "stage FE: {} hex20 elements, {} nodes, geostatic state set, Rayleigh damping alpha "
      "{:.4g} 1/s, beta {:.4g} s",
      model_->mesh().elements.size(), model_->node_count(), opt.damping.mass,
      opt.damping.stiffness);
}

c::RayleighDamping TrackSimulation::rayleigh_damping() const {
  c::RayleighDamping d;
  const Damping& dm = s_.damping;
  if (dm.rayleigh_alpha || dm.rayleigh_beta) {
    d.mass = dm.rayleigh_alpha.value_or(0.0);
    d.stiffness = dm.rayleigh_beta.value_or(0.0);
    return d;
  }
  const double xi = dm.ratio;
  const double w1 = 2.0 * std::numbers::pi * dm.frequencies[0];
  const double w2 = 2.0 * std::numbers::pi * dm.frequencies[1];
  d.mass = 2.0 * xi * w1 * w2 / (w1 + w2);
  d.stiffness = 2.0 * xi / (w1 + w2);
  return d;
}

}  // namespace trackbed::app::detail
