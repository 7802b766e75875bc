// The DEM-only model from primitives ([dem] of a scenario of kind "dem").
#include "dem_common.hpp"
#include "model_kinds.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <trackbed/granular/walls.hpp>

#include <cmath>
#include <map>
#include <random>
#include <sstream>

namespace trackbed::app::detail {

namespace {

class DemSimulation final : public Simulation {
 public:
  DemSimulation(const Scenario& s, const SimulationContext& ctx)
      : s_(s),
        ctx_(ctx),
        particles_pvd_(ctx.out_dir / "particles.pvd"),
        chains_pvd_(ctx.out_dir / "force_chains.pvd") {
    // Materials actually used, in file order.
    const DemPrimitives& d = s.dem;
    std::vector<std::string> used;
    auto use = [&](const std::string& n) {
      if (std::find(used.begin(), used.end(), n) == used.end()) used.push_back(n);
    };
    for (const auto& sp : d.spheres) use(sp.material);
    for (const auto& pl : d.planes) use(pl.material);
    for (const auto& pk : d.packs) use(pk.material);

    granular::EngineSettings es;
    es.gravity = d.gravity;
    es.contact = dem_contact_model(s, used);
    es.time_step_fraction = s.time.dem_dt_factor;
    es.time_step = s.time.dt;
    es.local_damping = d.local_damping;
    es.threads = ctx.threads;
    engine_ = granular::Engine(es);
    std::map<std::string, int> mat;
    for (const auto& n : used) mat[n] = engine_.add_material(dem_material(s.material(n)));

    // One template per (radius, material).
    std::map<std::pair<double, int>, int> templates;
    auto template_of = [&](double r, int m) {
      const auto key = std::make_pair(r, m);
      auto it = templates.find(key);
      if (it != templates.end()) return it->second;
      const int id =
          engine_.add_template(granular::ClumpTemplate::sphere(r, engine_.material(m).density, m));
      templates[key] = id;
      return id;
    };
    for (const DemSphere& sp : d.spheres) {
      granular::ClumpInit init;
      init.position = sp.position;
      init.velocity = sp.velocity;
      init.angular_velocity = sp.spin;
      const int c = engine_.add_clump(template_of(sp.radius, mat.at(sp.material)), init);
      if (sp.fixed) engine_.set_fixed(c, true);
    }
    std::mt19937_64 rng(s.seed);
    std::uniform_real_distribution<double> jitter(-1.0, 1.0);
    for (std::size_t i = 0; i < d.packs.size(); ++i) {
      const DemPack& pk = d.packs[i];
      const std::string p = fmt::format("dem.pack[{}]", i);  // for messages
      const Eigen::Vector3d lo = pk.min, hi = pk.max;
      const double r = pk.radius;
      const double pitch = 2.0 * r * pk.spacing;
      const double jit = pk.jitter * r;
      const auto limit = pk.count;
      const int tid = template_of(r, mat.at(pk.material));
      std::int64_t placed = 0;
      int n[3];
      for (int k = 0; k < 3; ++k) {
        n[k] = static_cast<int>(std::floor((hi[k] - lo[k] - 2 * r) / pitch)) + 1;
        if (n[k] < 1 || hi[k] - lo[k] < 2 * r) {
          throw std::invalid_argument(fmt::format(
              "{}: the box is thinner than one sphere diameter along axis {}; enlarge min/max or "
              "reduce radius",
              p, k));
        }
      }
      for (int iz = 0; iz < n[2] && (limit == 0 || placed < limit); ++iz) {
        for (int iy = 0; iy < n[1] && (limit == 0 || placed < limit); ++iy) {
          for (int ix = 0; ix < n[0] && (limit == 0 || placed < limit); ++ix) {
            granular::ClumpInit init;
            init.position = lo + Eigen::Vector3d::Constant(r) +
                            Eigen::Vector3d(ix * pitch, iy * pitch, iz * pitch);
            for (int k = 0; k < 3; ++k) init.position[k] += jit * jitter(rng);
            engine_.add_clump(tid, init);
            ++placed;
          }
        }
      }
      spdlog::info("{}: {} spheres of radius {} m", p, placed, r);
    }
    for (std::size_t i = 0; i < d.planes.size(); ++i) {
      const DemPlane& pl = d.planes[i];
      auto wall = std::make_shared<granular::PlaneWall>(fmt::format("plane{}", i), pl.point,
                                                        pl.normal, mat.at(pl.material));
      planes_.push_back(wall);
      engine_.add_boundary(wall);
    }
    for (std::size_t i = 0; i < d.probes.size(); ++i) {
      const DemProbe& dp = d.probes[i];
      Probe pr{dp.name, dp.what, static_cast<std::size_t>(dp.index)};
      const std::size_t limit = pr.what == "sphere" ? engine_.clump_count() : planes_.size();
      if (pr.index >= limit) {
        throw std::invalid_argument(fmt::format(
            "dem.probe[{}].index = {}: there are only {} {}s (indices from 0, in file order)", i,
            pr.index, limit, pr.what));
      }
      probes_.push_back(pr);
    }
    dt_ = engine_.estimate_time_step();
    if (es.time_step > 0) dt_ = es.time_step;
    engine_.set_time_step(dt_);
    spdlog::info("DEM model: {} spheres, {} clumps, {} planes, dt = {:.4g} s",
                 engine_.sphere_count(), engine_.clump_count(), planes_.size(), dt_);
  }

  void prepare(ProgressLine&) override {
    const auto e = engine_.energies();
    e0_ = e.kinetic_translational + e.kinetic_rotational;
    pe0_ = e.gravitational;
  }

  void advance_to(double t) override {
    const auto n = static_cast<std::int64_t>(std::llround((t - engine_.time()) / dt_));
    if (n > 0) engine_.step(n);
  }
  [[nodiscard]] double time() const override { return engine_.time(); }
  [[nodiscard]] double time_step() const override { return dt_; }

  [[nodiscard]] std::vector<std::string> columns() const override {
    std::vector<std::string> c{"time_s",
                               "kinetic_energy_j",
                               "gravitational_energy_j",
                               "elastic_energy_j",
                               "dissipated_energy_j",
                               "external_work_j",
                               "energy_balance_j",
                               "contacts",
                               "coordination_number"};
    for (const auto& w : planes_) {
      for (const char* a : {"fx_n", "fy_n", "fz_n"}) c.push_back(w->name() + "_" + a);
    }
    for (const auto& p : probes_) {
      if (p.what == "sphere") {
        for (const char* a : {"x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s", "wx_rad_s",
                              "wy_rad_s", "wz_rad_s"}) {
          c.push_back(p.name + "_" + a);
        }
      } else {
        for (const char* a : {"fx_n", "fy_n", "fz_n"}) c.push_back(p.name + "_" + a);
      }
    }
    return c;
  }

  void sample(std::vector<double>& row) const override {
    row.clear();
    const auto e = engine_.energies();
    const auto contacts = engine_.contacts();
    row.insert(row.end(), {engine_.time(), e.kinetic_translational + e.kinetic_rotational,
                           e.gravitational, e.elastic, e.dissipated, e.external_work, e.balance(),
                           static_cast<double>(contacts.size()), engine_.coordination_number()});
    for (const auto& w : planes_) {
      const Eigen::Vector3d f = w->force();
      row.insert(row.end(), {f.x(), f.y(), f.z()});
    }
    for (const auto& p : probes_) {
      if (p.what == "sphere") {
        const auto st = engine_.clump_state(static_cast<int>(p.index));
        row.insert(row.end(), {st.position.x(), st.position.y(), st.position.z(), st.velocity.x(),
                               st.velocity.y(), st.velocity.z(), st.angular_velocity.x(),
                               st.angular_velocity.y(), st.angular_velocity.z()});
      } else {
        const Eigen::Vector3d f = planes_[p.index]->force();
        row.insert(row.end(), {f.x(), f.y(), f.z()});
      }
    }
  }

  void write_frame(int frame) override {
    write_dem_frame(engine_, s_.output, ctx_.out_dir, frame, engine_.time(), particles_pvd_,
                    chains_pvd_);
  }

  void check_health() const override {
    const auto e = engine_.energies();
    const double ke = e.kinetic_translational + e.kinetic_rotational;
    const double bound = e0_ + std::abs(e.gravitational - pe0_) + std::abs(e.external_work) +
                         std::abs(e.elastic) + 1e-12;
    bool finite = std::isfinite(e.balance());
    for (const auto& x : engine_.sphere_positions()) finite = finite && x.allFinite();
    BlowupGuard guard;
    guard.max_overlap_ratio = 0.2;
    if (s_.time.dt > 0.0) guard.time_step_key = "time.dt";  // the step it was given
    guard.check(engine_.time(), ke, bound, max_overlap_ratio(engine_, engine_.contacts()), finite);
  }

  void save(Checkpoint& c) const override {
    std::ostringstream os(std::ios::binary);
    engine_.save(os);
    c.sections["dem"] = os.str();
    ByteWriter w;
    w.put(e0_);
    w.put(pe0_);
    c.sections["dem_run"] = w.bytes();
  }
  void load(const Checkpoint& c) override {
    std::istringstream is(c.section("dem"), std::ios::binary);
    engine_.load(is);
    ByteReader r(c.section("dem_run"));
    e0_ = r.get<double>();
    pe0_ = r.get<double>();
  }
  void restore_frames(std::int64_t frames) override {
    const auto n = static_cast<std::size_t>(frames);
    particles_pvd_.restore(n);
    if (s_.output.force_chains) chains_pvd_.restore(n);
  }
  void end_cycle(int) override {}
  void summarize(RunSummary& sum) const override {
    sum.spheres = engine_.sphere_count();
    sum.clumps = engine_.clump_count();
    sum.dem_mass_kg = 0.0;
    for (std::size_t c = 0; c < engine_.clump_count(); ++c)
      sum.dem_mass_kg += engine_.clump_state(static_cast<int>(c)).mass;
    sum.dem_steps = static_cast<std::uint64_t>(engine_.step_count());
    sum.dem_dt_s = dt_;
    sum.files.emplace_back("particles (ParaView)", "particles.pvd");
    if (s_.output.force_chains)
      sum.files.emplace_back("force chains (ParaView)", "force_chains.pvd");
  }
  [[nodiscard]] double sphere_steps() const override {
    return static_cast<double>(engine_.step_count()) * static_cast<double>(engine_.sphere_count());
  }
  [[nodiscard]] std::string stage() const override { return "dem"; }

 private:
  struct Probe {
    std::string name, what;
    std::size_t index;
  };
  const Scenario& s_;
  SimulationContext ctx_;
  granular::Engine engine_;
  std::vector<std::shared_ptr<granular::PlaneWall>> planes_;
  std::vector<Probe> probes_;
  continuum::PvdCollection particles_pvd_, chains_pvd_;
  double dt_ = 0.0, e0_ = 0.0, pe0_ = 0.0;
};

}  // namespace

std::unique_ptr<Simulation> make_dem_simulation(const Scenario& s, const SimulationContext& ctx) {
  return std::make_unique<DemSimulation>(s, ctx);
}

}  // namespace trackbed::app::detail
