// The FEM-only model from primitives ([fem] of a scenario of kind "fem"): a
// structured hex20 block, rollers on the sides, the bottom held, optional
// self-weight (geostatic start), the load history as a uniform pressure on a
// patch of the top face, Newmark dynamics; point probes as CSV.
#include "fe_material.hpp"
#include "model_kinds.hpp"
#include "trackbed/app/plastic_zone.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <trackbed/continuum/mesh_generator.hpp>
#include <trackbed/continuum/model.hpp>
#include <trackbed/continuum/newmark.hpp>
#include <trackbed/continuum/static_solver.hpp>
#include <trackbed/continuum/vtu.hpp>

#include <cmath>
#include <cstring>
#include <sstream>

namespace trackbed::app::detail {

namespace {

namespace c = trackbed::continuum;

class FemSimulation final : public Simulation {
 public:
  FemSimulation(const Scenario& s, const SimulationContext& ctx)
      : s_(s), fem_(s.fem.value()), ctx_(ctx), pvd_(ctx.out_dir / "substructure.pvd") {}

  void prepare(ProgressLine&) override {
    c::BoxMeshSpec spec;
    const FemBlock& block = fem_.block;
    spec.lengths = {block.size[0], block.size[1], block.size[2]};
    spec.nx = static_cast<int>(block.elements[0]);
    spec.ny = static_cast<int>(block.elements[1]);
    spec.nz = static_cast<int>(block.elements[2]);
    spec.block_name = "block";
    const Material& m = s_.material(block.material);
    model_ = std::make_unique<c::Model>(c::make_box_mesh(spec),
                                        std::vector<c::Region>{{fe_material(m), m.density}});
    apply_boundary_conditions(s_.boundary, *model_, "z_min");
    fg_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(model_->dof_count()));
    if (fem_.gravity) {
      fg_ = c::geostatic_initialize(*model_, Eigen::Vector3d(0, 0, -9.81), 2);
    }
    // The loaded patch of the top face (all of it when the patch is empty).
    const double x0 = fem_.load_patch[0], x1 = fem_.load_patch[1];
    const double y0 = fem_.load_patch[2], y1 = fem_.load_patch[3];
    const bool all = x1 <= x0 || y1 <= y0;
    for (const auto& f : model_->face_set("z_max")) {
      Eigen::Vector3d ctr = Eigen::Vector3d::Zero();
      for (int k = 0; k < 4; ++k) {
        const auto node =
            model_->mesh().elements[static_cast<std::size_t>(f.element)][static_cast<std::size_t>(
                c::kHex20FaceNodes[static_cast<std::size_t>(f.face)][static_cast<std::size_t>(k)])];
        ctr += 0.25 * model_->mesh().nodes[static_cast<std::size_t>(node)];
      }
      if (all || (ctr.x() > x0 && ctr.x() < x1 && ctr.y() > y0 && ctr.y() < y1))
        patch_.push_back(f);
    }
    if (patch_.empty()) {
      throw std::invalid_argument(
          "fem.load_patch contains no face centre of the top face; widen the patch or refine the "
          "mesh");
    }
    area_ = model_->face_area(patch_);
    unit_ = Eigen::VectorXd::Zero(fg_.size());
    model_->add_face_pressure(patch_, 1.0 / area_, unit_);  // a 1 N resultant
    c::DynamicOptions opt;
    opt.damping.mass = fem_.rayleigh_alpha;
    opt.damping.stiffness = fem_.rayleigh_beta;
    newmark_ = std::make_unique<c::Newmark>(*model_, opt);
    const Eigen::VectorXd fg = fg_, unit = unit_;
    std::shared_ptr<const LoadHistory> load = s_.load;
    newmark_->set_load([fg, unit, load](double t, Eigen::VectorXd& f) {
      f += fg;
      if (load) f += load->force(t) * unit;
    });
    newmark_->initialize(0.0);
    dt_ = s_.time.dt;
    for (std::size_t i = 0; i < fem_.probes.size(); ++i) {
      const FemProbe& pr = fem_.probes[i];
      if (!model_->locate(pr.point)) {
        throw std::invalid_argument(fmt::format("fem.probe[{}].point lies outside the block", i));
      }
      probes_.emplace_back(pr.name, pr.point);
    }
    spdlog::info("FEM model: {} hex20 elements, {} nodes, loaded patch {:.4g} m^2, dt {:.4g} s",
                 model_->mesh().elements.size(), model_->node_count(), area_, dt_);
  }

  void advance_to(double t) override {
    while (newmark_->time() < t - 0.5 * dt_) newmark_->step(dt_);
  }
  [[nodiscard]] double time() const override { return newmark_->time(); }
  [[nodiscard]] double time_step() const override { return dt_; }

  [[nodiscard]] std::vector<std::string> columns() const override {
    std::vector<std::string> c{"time_s", "load_n", "reaction_z_n"};
    for (const auto& [name, x] : probes_) {
      for (const char* a : {"ux_m", "uy_m", "uz_m", "sxx_pa", "syy_pa", "szz_pa"}) {
        c.push_back(name + "_" + a);
      }
    }
    return c;
  }
  void sample(std::vector<double>& row) const override {
    row.clear();
    const Eigen::VectorXd r = newmark_->reactions();
    double rz = 0.0;
    for (Eigen::Index i = 2; i < r.size(); i += 3) rz += r[i];
    row.insert(row.end(), {time(), s_.load ? s_.load->force(time()) : 0.0, rz});
    newmark_->update_material_points();
    note_largest_stress();
    for (const auto& [name, x] : probes_) {
      const auto p = model_->probe(x, newmark_->displacement());
      row.insert(row.end(), {p.displacement.x(), p.displacement.y(), p.displacement.z(),
                             p.stress[0], p.stress[1], p.stress[2]});
    }
  }
  void write_frame(int frame) override {
    newmark_->update_material_points();
    note_largest_stress();
    std::vector<c::VtuField> pd;
    pd.push_back(c::vector_field_from_dofs("displacement", newmark_->displacement()));
    pd.push_back(c::symmetric_tensor_field("stress", model_->nodal_stress()));
    pd.push_back(c::scalar_field("eq_plastic_strain", model_->nodal_eq_plastic_strain()));
    const std::string name = fmt::format("substructure_{:06d}.vtu", frame);
    c::write_vtu(ctx_.out_dir / name, model_->mesh(), pd);
    pvd_.add(time(), ctx_.out_dir / name);
  }
  void check_health() const override {
    if (!newmark_->displacement().allFinite()) {
      throw BlowupError(fmt::format(
          "blow-up at t = {:.6g} s: the FE displacement is not finite. Likely cause: a material "
          "or load out of range; check [materials] and the load",
          time()));
    }
  }
  void save(Checkpoint& ck) const override {
    std::ostringstream os(std::ios::binary);
    newmark_->write(os);
    ck.sections["fe"] = os.str();
    ck.sections["fem_largest_stress"] =
        std::string(reinterpret_cast<const char*>(&max_szz_), sizeof max_szz_);
  }
  void load(const Checkpoint& ck) override {
    std::istringstream is(ck.section("fe"), std::ios::binary);
    newmark_->read(is);
    const std::string& m = ck.section("fem_largest_stress");
    if (m.size() != sizeof max_szz_) {
      throw std::runtime_error(
          "checkpoint: section fem_largest_stress has the wrong size; the checkpoint is damaged "
          "or from another trackbed: rerun without --resume");
    }
    std::memcpy(&max_szz_, m.data(), sizeof max_szz_);
  }
  void restore_frames(std::int64_t frames) override {
    pvd_.restore(static_cast<std::size_t>(frames));
  }
  void end_cycle(int) override {}
  void summarize(RunSummary& sum) const override {
    sum.elements = model_->mesh().elements.size();
    sum.fe_steps = static_cast<std::uint64_t>(std::llround(time() / dt_));
    newmark_->update_material_points();
    note_largest_stress();
    sum.max_stress_pa = {
        {"block: largest Gauss-point |sigma_zz| over the time-series samples and frames",
         max_szz_}};
    // The plastic zone as the track model reports it, over the whole block;
    // the depth is measured down from the block's top face.
    const double threshold = s_.output.plastic_strain_threshold;
    const PlasticZone zone =
        plastic_zone(*model_, model_->gauss_point_volumes(), model_->gauss_point_positions(),
                     threshold, fem_.block.size[2]);
    sum.plastic_zone_volume_m3 = zone.volume;
    sum.plastic_zone_depth_m = zone.depth;
    sum.values.emplace_back("yielded_volume_m3", zone.yielded_volume);
    sum.values.emplace_back("plastic_strain_threshold", threshold);
    sum.files.emplace_back("block (ParaView)", "substructure.pvd");
  }
  [[nodiscard]] std::string stage() const override { return "fem"; }

  /// Raises max_szz_ to the largest Gauss-point |sigma_zz| now [Pa] (the points
  /// must be up to date: update_material_points()).
  void note_largest_stress() const {
    for (const auto& p : model_->material_points())
      max_szz_ = std::max(max_szz_, std::abs(p.stress[2]));
  }

 private:
  const Scenario& s_;
  const FemPrimitives& fem_;  ///< s_.fem: the loader requires [fem] for this kind
  SimulationContext ctx_;
  c::PvdCollection pvd_;
  std::unique_ptr<c::Model> model_;
  std::unique_ptr<c::Newmark> newmark_;
  Eigen::VectorXd fg_, unit_;
  std::vector<c::FaceRef> patch_;
  double area_ = 1.0, dt_ = 1e-3;
  /// The largest Gauss-point |sigma_zz| seen at a sample or frame [Pa] (from the
  /// start: a resumed run's maximum covers only its own segment; the summary of
  /// the interrupted segment had the earlier part).
  mutable double max_szz_ = 0.0;
  std::vector<std::pair<std::string, Eigen::Vector3d>> probes_;
};

}  // namespace

std::unique_ptr<Simulation> make_fem_simulation(const Scenario& s, const SimulationContext& ctx) {
  return std::make_unique<FemSimulation>(s, ctx);
}

}  // namespace trackbed::app::detail
