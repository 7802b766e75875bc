// Engine force pass: the sphere-sphere pair loop and the boundary contacts, in one parallel region.
#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <exception>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include <fmt/format.h>

#include "engine_impl.hpp"
#include "trackbed/granular/engine.hpp"

namespace trackbed::granular {

using detail::BoundaryKey;
using detail::seconds_since;
using detail::StepClock;

namespace {

// Keeps a narrow phase's overlapping contacts only (gap < 0), sorted by key (stable:
// a boundary's order among equal keys is kept).
void drop_separated_and_sort(std::vector<BoundaryContact>& c) {
  std::erase_if(c, [](const BoundaryContact& x) { return !(x.gap < 0.0); });
  auto key = [](const BoundaryContact& x) { return BoundaryKey{x.sphere, x.feature}; };
  bool sorted = true;
  for (std::size_t k = 1; k < c.size() && sorted; ++k) sorted = !(key(c[k]) < key(c[k - 1]));
  if (!sorted)
    std::stable_sort(c.begin(), c.end(), [&](const BoundaryContact& a, const BoundaryContact& b) {
      return key(a) < key(b);
    });
}

// Everything the templated pair loop reads, as plain pointers.
struct PairLoopData {
  const Eigen::Vector3d* x;
  const Eigen::Vector3d* v;
  const Eigen::Vector3d* w;
  const double* r;
  const double* m;
  const std::int32_t* mat;
  const std::int64_t* off;
  const NeighborList::Entry* ent;
  const Eigen::Vector3d* shift;
  ContactHistory* hist;
  Eigen::Vector3d* entry_force;
  std::uint8_t* touching;
  const std::array<double, 2>* geom;  // per entry: sqrt(R*), m*
  const PairConstants* pair;
  std::size_t nmat;
  double dt;
  std::int64_t n;
};

// Pairs found per batch: the first pass fills a batch (cheap distance test, no
// unpredictable branch: a hit is stored and the count advanced by 0 or 1); with one
// material a gather pass copies the touching pairs' data into structure-of-arrays
// form, a packed pass runs the whole contact law over them (contact_force_plain:
// branch-free, so it vectorises; square roots and divisions go packed), and a last
// pass adds the forces and writes the histories in entry order. About 24 KiB of
// stack, L1-resident.
constexpr std::int64_t kPairBatchSize = 64;

// The packed contact law pays where vectors hold 4 or more doubles (AVX2, AVX-512:
// TRACKBED_NATIVE_ARCH on such a CPU, about 1.4x on the dense sphere pack); with the
// 2-wide x86-64 baseline the gather and scatter cost more than it saves, and the
// per-pair scalar law is kept.
#if defined(__AVX2__) || defined(__AVX512F__)
constexpr bool kPackedContactLaw = true;
#else
constexpr bool kPackedContactLaw = false;
#endif

// One batch of touching pairs in structure-of-arrays form.
struct PairBatch {
  // Pass 1: the distance test.
  double dx[kPairBatchSize], dy[kPairBatchSize], dz[kPairBatchSize];  // x_i - x_j [m]
  double dist2[kPairBatchSize];                                       // |dx|^2 [m^2]
  double rsum[kPairBatchSize];                                        // r_i + r_j [m]
  std::int64_t e[kPairBatchSize];                                     // neighbour entry
  std::int64_t i[kPairBatchSize];                                     // owning sphere
  // Gather pass: the touching pairs' data.
  double ri[kPairBatchSize], rj[kPairBatchSize];                              // radii [m]
  double sqrt_r[kPairBatchSize], m_eff[kPairBatchSize];                       // sqrt(R*), m*
  double vx[kPairBatchSize], vy[kPairBatchSize], vz[kPairBatchSize];          // v_i - v_j [m/s]
  double wix[kPairBatchSize], wiy[kPairBatchSize], wiz[kPairBatchSize];       // w_i [rad/s]
  double wjx[kPairBatchSize], wjy[kPairBatchSize], wjz[kPairBatchSize];       // w_j [rad/s]
  double sx[kPairBatchSize], sy[kPairBatchSize], sz[kPairBatchSize];          // spring (in/out)
  double h_time[kPairBatchSize], h_kt[kPairBatchSize], h_fd[kPairBatchSize];  // history (in/out)
  // Packed pass: results.
  double fx[kPairBatchSize], fy[kPairBatchSize], fz[kPairBatchSize];  // force on i [N]
  double tx[kPairBatchSize], ty[kPairBatchSize], tz[kPairBatchSize];  // n x F [N]
  double ai[kPairBatchSize], aj[kPairBatchSize];                      // lever lengths r - xn/2 [m]
  double el[kPairBatchSize], di[kPairBatchSize];                      // energies [J]
};

template <class N, class D, class T, bool kEnergy, bool kPeriodic, bool kOneMaterial>
void pair_loop(const PairLoopData& d, Eigen::Vector3d* __restrict f, Eigen::Vector3d* __restrict tq,
               Eigen::Vector3d* __restrict f_spill, Eigen::Vector3d* __restrict t_spill,
               std::int64_t i0, std::int64_t i1, double& elastic, double& dissipated) {
  // Spheres [i0, i1) are this part's own: their forces go to f, tq directly (no other
  // part writes there); a partner j >= i1 (half lists: j > i) goes to the part's spill
  // buffers, indexed j - i1, added in part order after all parts finished.
  // Local restrict copies: stores through the history and force arrays cannot then
  // force reloads of the pointers themselves.
  const Eigen::Vector3d* __restrict x = d.x;
  const Eigen::Vector3d* __restrict v = d.v;
  const Eigen::Vector3d* __restrict w = d.w;
  const double* __restrict r = d.r;
  const std::int32_t* __restrict mat = d.mat;
  const std::int64_t* __restrict off = d.off;
  const NeighborList::Entry* __restrict ent = d.ent;
  const Eigen::Vector3d* __restrict shift = d.shift;
  ContactHistory* __restrict hist = d.hist;
  Eigen::Vector3d* __restrict entry_force = d.entry_force;
  std::uint8_t* __restrict touching = d.touching;
  const std::array<double, 2>* __restrict geom = d.geom;
  const PairConstants* __restrict pair = d.pair;
  const std::size_t nmat = d.nmat;
  const PairConstants p0 = pair[0];
  const double dt = d.dt;
  double el = 0.0, di = 0.0;
  PairBatch hb;
  std::int64_t i = i0, e = i0 < i1 ? off[i0] : 0;
  while (i < i1) {
    // Pass 1: distance test of the next entries, touching ones into the batch.
    std::int64_t cnt = 0;
    while (i < i1 && cnt < kPairBatchSize) {
      const std::int64_t e_end = std::min(off[i + 1], e + (kPairBatchSize - cnt));
      const Eigen::Vector3d xi = x[i];
      const double ri = r[i];
      for (; e < e_end; ++e) {
        const std::int32_t j = ent[e].j;
        Eigen::Vector3d dx;
        if constexpr (kPeriodic)
          dx = xi - (x[j] + shift[ent[e].image]);
        else
          dx = xi - x[j];
        const double rsum = ri + r[j];
        const double dist2 = dx.squaredNorm();
        const bool touch = dist2 < rsum * rsum;
        if (touching[e] && !touch) hist[e] = ContactHistory{};  // contact ended
        touching[e] = touch ? 1 : 0;
        hb.dx[cnt] = dx.x();
        hb.dy[cnt] = dx.y();
        hb.dz[cnt] = dx.z();
        hb.dist2[cnt] = dist2;
        hb.rsum[cnt] = rsum;
        hb.e[cnt] = e;
        hb.i[cnt] = i;
        cnt += touch ? 1 : 0;
      }
      if (e == off[i + 1])
        ++i;
      else
        break;  // batch full inside sphere i's entries
    }
    if constexpr (kOneMaterial && kPackedContactLaw) {
      // Gather: the touching pairs' radii, velocities, spins and histories.
      for (std::int64_t k = 0; k < cnt; ++k) {
        const std::int64_t ii = hb.i[k], ee = hb.e[k];
        const std::int32_t j = ent[ee].j;
        hb.ri[k] = r[ii];
        hb.rj[k] = r[j];
        hb.sqrt_r[k] = geom[ee][0];
        hb.m_eff[k] = geom[ee][1];
        const Eigen::Vector3d dv = v[ii] - v[j];
        hb.vx[k] = dv.x();
        hb.vy[k] = dv.y();
        hb.vz[k] = dv.z();
        hb.wix[k] = w[ii].x();
        hb.wiy[k] = w[ii].y();
        hb.wiz[k] = w[ii].z();
        hb.wjx[k] = w[j].x();
        hb.wjy[k] = w[j].y();
        hb.wjz[k] = w[j].z();
        const ContactHistory& h = hist[ee];
        hb.sx[k] = h.shear.x();
        hb.sy[k] = h.shear.y();
        hb.sz[k] = h.shear.z();
        hb.h_time[k] = h.damping_time;
        hb.h_kt[k] = h.tangential_stiffness;
        hb.h_fd[k] = h.damping_force;
      }
      // Packed: geometry, contact-point velocity and the contact law (DESIGN.md eqs.
      // (1)-(6)); the torques follow from n x F (arm_i = -a_i n, arm_j = a_j n).
      for (std::int64_t k = 0; k < cnt; ++k) {
        const double dist = std::sqrt(hb.dist2[k]);
        const double inv = 1.0 / dist;
        const PlainVector n{hb.dx[k] * inv, hb.dy[k] * inv, hb.dz[k] * inv};
        const double xn = hb.rsum[k] - dist;
        const double a_i = hb.ri[k] - 0.5 * xn, a_j = hb.rj[k] - 0.5 * xn;
        // v_i + w_i x (-a_i n) - v_j - w_j x (a_j n) = dv - (a_i w_i + a_j w_j) x n.
        const double ux = a_i * hb.wix[k] + a_j * hb.wjx[k];
        const double uy = a_i * hb.wiy[k] + a_j * hb.wjy[k];
        const double uz = a_i * hb.wiz[k] + a_j * hb.wjz[k];
        const PlainVector vel{hb.vx[k] - (uy * n.z - uz * n.y), hb.vy[k] - (uz * n.x - ux * n.z),
                              hb.vz[k] - (ux * n.y - uy * n.x)};
        const NormalPart np = normal_part<N, D>(p0, xn, hb.sqrt_r[k], hb.m_eff[k]);
        PlainHistory h{{hb.sx[k], hb.sy[k], hb.sz[k]}, hb.h_time[k], hb.h_kt[k], hb.h_fd[k]};
        const PlainForce cf =
            contact_force_plain<N, D, T>(p0, n, xn, vel, hb.sqrt_r[k], hb.m_eff[k], np, h, dt);
        hb.sx[k] = h.shear.x;
        hb.sy[k] = h.shear.y;
        hb.sz[k] = h.shear.z;
        hb.h_time[k] = h.damping_time;
        hb.h_kt[k] = h.tangential_stiffness;
        hb.h_fd[k] = h.damping_force;
        hb.fx[k] = cf.force.x;
        hb.fy[k] = cf.force.y;
        hb.fz[k] = cf.force.z;
        hb.tx[k] = n.y * cf.force.z - n.z * cf.force.y;
        hb.ty[k] = n.z * cf.force.x - n.x * cf.force.z;
        hb.tz[k] = n.x * cf.force.y - n.y * cf.force.x;
        hb.ai[k] = a_i;
        hb.aj[k] = a_j;
        hb.el[k] = cf.elastic_energy;
        hb.di[k] = cf.dissipated;
      }
      // Scatter in entry order: forces, torques (arm x F = -a_i n x F, a_j n x F),
      // histories, entry forces, energies.
      for (std::int64_t k = 0; k < cnt; ++k) {
        const std::int64_t ii = hb.i[k], ee = hb.e[k];
        const std::int32_t j = ent[ee].j;
        const Eigen::Vector3d fo(hb.fx[k], hb.fy[k], hb.fz[k]);
        const Eigen::Vector3d nf(hb.tx[k], hb.ty[k], hb.tz[k]);
        f[ii] += fo;
        tq[ii] -= hb.ai[k] * nf;
        if (j < i1) {
          f[j] -= fo;
          tq[j] -= hb.aj[k] * nf;
        } else {
          f_spill[j - i1] -= fo;
          t_spill[j - i1] -= hb.aj[k] * nf;
        }
        ContactHistory& h = hist[ee];
        h.shear = Eigen::Vector3d(hb.sx[k], hb.sy[k], hb.sz[k]);
        h.damping_time = hb.h_time[k];
        h.tangential_stiffness = hb.h_kt[k];
        h.damping_force = hb.h_fd[k];
        entry_force[ee] = fo;
        if constexpr (kEnergy) {
          el += hb.el[k];
          di += hb.di[k];
        }
      }
      continue;
    }
    // The contact law per touching pair (several materials: with its pair constants).
    for (std::int64_t k = 0; k < cnt; ++k) {
      const std::int64_t ii = hb.i[k], ee = hb.e[k];
      const std::int32_t j = ent[ee].j;
      const double ri = r[ii], rj = r[j];
      const double dist = std::sqrt(hb.dist2[k]);
      ContactGeometry g;
      g.normal = Eigen::Vector3d(hb.dx[k], hb.dy[k], hb.dz[k]) * (1.0 / dist);
      g.overlap = hb.rsum[k] - dist;
      const Eigen::Vector3d arm_i = -(ri - 0.5 * g.overlap) * g.normal;
      const Eigen::Vector3d arm_j = (rj - 0.5 * g.overlap) * g.normal;
      g.velocity = (v[ii] + w[ii].cross(arm_i)) - (v[j] + w[j].cross(arm_j));
      g.sqrt_effective_radius = geom[ee][0];
      g.effective_radius = g.sqrt_effective_radius * g.sqrt_effective_radius;
      g.effective_mass = geom[ee][1];
      const PairConstants& p =
          kOneMaterial
              ? p0
              : pair[static_cast<std::size_t>(mat[ii]) * nmat + static_cast<std::size_t>(mat[j])];
      const ContactForce cf = contact_force<N, D, T>(p, g, hist[ee], dt);
      f[ii] += cf.force;
      tq[ii] += arm_i.cross(cf.force);
      if (j < i1) {
        f[j] -= cf.force;
        tq[j] -= arm_j.cross(cf.force);
      } else {
        f_spill[j - i1] -= cf.force;
        t_spill[j - i1] -= arm_j.cross(cf.force);
      }
      entry_force[ee] = cf.force;
      if constexpr (kEnergy) {
        el += cf.elastic_energy;
        di += cf.dissipated;
      }
    }
  }
  elastic += el;
  dissipated += di;
}

}  // namespace

void Engine::compute_forces() {
  Impl& m = *impl_;
  const auto n = static_cast<std::int64_t>(sphere_count());
  const int nt = m.team;
  PairLoopData d{sphere_x_.data(),
                 sphere_v_.data(),
                 sphere_w_.data(),
                 sphere_radius_.data(),
                 sphere_mass_.data(),
                 sphere_material_.data(),
                 m.nlist.offsets().data(),
                 m.nlist.entries().data(),
                 m.nlist.shifts().data(),
                 m.hist.data(),
                 m.entry_force.data(),
                 m.touching.data(),
                 m.pair_geom.data(),
                 pair_.data(),
                 materials_.size(),
                 dt_,
                 n};
  const bool energy = settings_.track_energy;
  const bool periodic = settings_.periodic.any();
  const bool one_material = materials_.size() == 1;

  // 1. Boundaries. One that searches by sphere range is prepared here and searched in
  //    the parallel region, each part for its own spheres. Any other runs its narrow
  //    phase here (one virtual call, serial: it may run its own parallel search); its
  //    contacts are sorted by key and split over the parts in the region.
  const SphereView view{sphere_x_, sphere_v_, sphere_radius_,
                        m.epoch,   m.skin,    m.need_build ? 0.0 : m.max_radius};
  const std::size_t nbnd = boundaries_.size();
  StepTimings& tm = m.timings;
  tm.boundary_contacts.resize(nbnd, 0.0);
  tm.boundary_reactions.resize(nbnd, 0.0);
  tm.pair_loop.resize(static_cast<std::size_t>(nt), 0.0);
  tm.part_busy.resize(static_cast<std::size_t>(nt), 0.0);
  m.t_boundary_times.assign(2 * static_cast<std::size_t>(nt) * nbnd, 0.0);
  double* const bt = m.t_boundary_times.data();
  m.by_range.resize(boundaries_.size());
  for (std::size_t b = 0; b < boundaries_.size(); ++b) {
    auto& bs = m.bstate[b];
    Boundary& bnd = *boundaries_[b];
    bs.parts.resize(static_cast<std::size_t>(nt));
    m.by_range[b] = bnd.finds_contacts_by_range() ? 1 : 0;
    const auto t0 = StepClock::now();
    if (m.by_range[b]) {
      bnd.prepare_contacts(view, 0.0, nt);
      tm.boundary_contacts[b] += seconds_since(t0);
      continue;
    }
    bs.serial.clear();
    bnd.find_contacts(view, 0.0, bs.serial);
    drop_separated_and_sort(bs.serial);
    tm.boundary_contacts[b] += seconds_since(t0);
    if (!bs.serial.empty() && (bs.serial.front().sphere < 0 || bs.serial.back().sphere >= n))
      throw std::runtime_error(fmt::format(
          "boundary '{}' reported sphere {} of {}", bnd.name(),
          bs.serial.front().sphere < 0 ? bs.serial.front().sphere : bs.serial.back().sphere, n));
  }
  const std::size_t nm = materials_.size();

  // 2. One parallel region: per part (fixed per list build, balanced by entries) the
  //    sphere-sphere contacts (each part zeroes and fills its own sphere range and its
  //    spill), then its spheres' boundary contacts.
  dispatch_contact_model(settings_.contact, [&](auto normal, auto damping, auto tangential) {
    using N = decltype(normal);
    using D = decltype(damping);
    using T = decltype(tangential);
    // Part t's contacts with boundary b: found here (by range) or taken from the
    // serial narrow phase; forces by the sphere-sphere kernel with R_b = m_b = infinity
    // (eqs (1)-(6)); histories matched by key with the last pass's contacts, whose parts
    // in order are sorted by key (a merge walk from sphere i0 on).
    auto boundary_part = [&](std::size_t b, int t, std::int64_t i0, std::int64_t i1) {
      auto& bs = m.bstate[b];
      auto& bp = bs.parts[static_cast<std::size_t>(t)];
      bp.found.clear();
      bp.error = nullptr;
      bp.apply_error = nullptr;
      try {
        if (m.by_range[b]) {
          Boundary& bnd = *boundaries_[b];
          bnd.find_contacts_in(view, 0.0, t, static_cast<std::int32_t>(i0),
                               static_cast<std::int32_t>(i1), bp.found);
          drop_separated_and_sort(bp.found);
          if (!bp.found.empty() && (bp.found.front().sphere < i0 || bp.found.back().sphere >= i1))
            throw std::runtime_error(fmt::format(
                "boundary '{}' reported sphere {} for the sphere range [{}, {})", bnd.name(),
                bp.found.front().sphere < i0 ? bp.found.front().sphere : bp.found.back().sphere, i0,
                i1));
        } else {
          auto by_sphere = [](const BoundaryContact& c, std::int64_t s) { return c.sphere < s; };
          const auto a = std::lower_bound(bs.serial.begin(), bs.serial.end(), i0, by_sphere);
          const auto e = std::lower_bound(a, bs.serial.end(), i1, by_sphere);
          bp.found.assign(a, e);
        }
      } catch (...) {
        bp.error = std::current_exception();
        bp.found.clear();
      }
      const std::size_t nb = bp.found.size();
      bp.hist.resize(nb);
      bp.force_on_boundary.resize(nb);
      bp.energy.resize(nb);
      const PairConstants* prow =
          pair_.data() + static_cast<std::size_t>(boundaries_[b]->material());
      const auto& last = bs.last;
      const std::size_t np = last.size();
      std::size_t p = static_cast<std::size_t>(
          std::upper_bound(bs.last_bounds.begin(), bs.last_bounds.end(), i0) -
          bs.last_bounds.begin());
      p = p > 0 ? p - 1 : 0;
      std::size_t o = 0;
      for (std::size_t k = 0; k < nb; ++k) {
        const BoundaryContact& c = bp.found[k];
        const BoundaryKey key{c.sphere, c.feature};
        while (p < np) {
          const auto& lf = last[p].found;
          if (o == lf.size()) {
            ++p;
            o = 0;
          } else if (BoundaryKey{lf[o].sphere, lf[o].feature} < key) {
            ++o;
          } else {
            break;
          }
        }
        ContactHistory h =
            p < np && BoundaryKey{last[p].found[o].sphere, last[p].found[o].feature} == key
                ? last[p].hist[o]
                : ContactHistory{};
        const auto i = static_cast<std::size_t>(c.sphere);
        ContactGeometry g;
        g.normal = c.normal;
        g.overlap = -c.gap;
        const Eigen::Vector3d arm = c.point - sphere_x_[i];
        g.velocity = sphere_v_[i] + sphere_w_[i].cross(arm) - c.velocity;
        g.effective_radius = sphere_radius_[i];
        g.sqrt_effective_radius = std::sqrt(sphere_radius_[i]);
        g.effective_mass = sphere_mass_[i];
        const PairConstants& pc = prow[static_cast<std::size_t>(sphere_material_[i]) * nm];
        const ContactForce cf = contact_force<N, D, T>(pc, g, h, dt_);
        bp.force_on_boundary[k] = -cf.force;
        bp.hist[k] = h;
        bp.energy[k] = {cf.elastic_energy, cf.dissipated, cf.force.dot(c.velocity)};
      }
    };
#pragma omp parallel num_threads(nt)
    {
      const int tn = omp_get_num_threads();
      for (int t = omp_get_thread_num(); t < nt; t += tn) {
        const auto tt = static_cast<std::size_t>(t);
        const auto busy0 = StepClock::now();
        const std::int64_t i0 = m.part[tt], i1 = m.part[tt + 1];
        std::fill(sphere_f_.data() + i0, sphere_f_.data() + i1, Eigen::Vector3d::Zero());
        std::fill(sphere_t_.data() + i0, sphere_t_.data() + i1, Eigen::Vector3d::Zero());
        std::fill(m.tforce[tt].begin(), m.tforce[tt].end(), Eigen::Vector3d::Zero());
        std::fill(m.ttorque[tt].begin(), m.ttorque[tt].end(), Eigen::Vector3d::Zero());
        double& el = m.t_elastic[tt];
        double& di = m.t_dissipated[tt];
        el = 0.0;
        di = 0.0;
        Eigen::Vector3d* f = sphere_f_.data();
        Eigen::Vector3d* tq = sphere_t_.data();
        Eigen::Vector3d* fs = m.tforce[tt].data();
        Eigen::Vector3d* ts = m.ttorque[tt].data();
        auto run = [&](auto energy_c, auto periodic_c, auto one_c) {
          pair_loop<N, D, T, decltype(energy_c)::value, decltype(periodic_c)::value,
                    decltype(one_c)::value>(d, f, tq, fs, ts, i0, i1, el, di);
        };
        auto with_one = [&](auto e, auto per) {
          if (one_material)
            run(e, per, std::true_type{});
          else
            run(e, per, std::false_type{});
        };
        auto with_periodic = [&](auto e) {
          if (periodic)
            with_one(e, std::true_type{});
          else
            with_one(e, std::false_type{});
        };
        if (energy)
          with_periodic(std::true_type{});
        else
          with_periodic(std::false_type{});
        auto tb = StepClock::now();
        tm.pair_loop[tt] += std::chrono::duration<double>(tb - busy0).count();
        // The part's sphere-boundary contacts (same kernel with R_b = m_b = infinity),
        // histories matched with the last pass's by key.
        for (std::size_t b = 0; b < nbnd; ++b) {
          boundary_part(b, t, i0, i1);
          const auto te = StepClock::now();
          bt[2 * (tt * nbnd + b)] += std::chrono::duration<double>(te - tb).count();
          tb = te;
        }
        tm.part_busy[tt] += std::chrono::duration<double>(tb - busy0).count();
      }
      // 3. Sums onto the spheres, each part by its own thread after all contacts are
      //    done: per sphere, the spills of the parts before it in part order, then the
      //    boundary forces in boundary and contact order (the order of a serial sum:
      //    deterministic for a fixed thread count).
#pragma omp barrier
      bool failed = false;
      for (const auto& bs : m.bstate)
        for (const auto& bp : bs.parts) failed = failed || bp.error != nullptr;
      for (int t = omp_get_thread_num(); t < nt; t += tn) {
        const auto tt = static_cast<std::size_t>(t);
        const auto busy0 = StepClock::now();
        const std::int64_t i0 = m.part[tt], i1 = m.part[tt + 1];
        for (int u = 0; u < t; ++u) {
          const auto uu = static_cast<std::size_t>(u);
          const std::int64_t base = m.part[uu + 1];
          const std::int64_t k0 = std::max<std::int64_t>(0, i0 - base);
          const std::int64_t k1 =
              std::min<std::int64_t>(static_cast<std::int64_t>(m.tforce[uu].size()), i1 - base);
          for (std::int64_t k = k0; k < k1; ++k) {
            sphere_f_[base + k] += m.tforce[uu][k];
            sphere_t_[base + k] += m.ttorque[uu][k];
          }
        }
        for (std::size_t b = 0; b < boundaries_.size(); ++b) {
          const auto& bp = m.bstate[b].parts[tt];
          for (std::size_t k = 0; k < bp.found.size(); ++k) {
            const auto i = static_cast<std::size_t>(bp.found[k].sphere);
            const Eigen::Vector3d f = -bp.force_on_boundary[k];
            sphere_f_[i] += f;
            sphere_t_[i] += (bp.found[k].point - sphere_x_[i]).cross(f);
          }
          // The reactions of a boundary that works by range, from the same thread
          // (its contacts stay in this thread's cache); unless a narrow phase failed.
          if (m.by_range[b] && !failed) {
            const auto ta = StepClock::now();
            try {
              boundaries_[b]->apply_contact_forces_in(t, bp.found, bp.force_on_boundary);
            } catch (...) {
              m.bstate[b].parts[tt].apply_error = std::current_exception();
            }
            bt[2 * (tt * nbnd + b) + 1] += seconds_since(ta);
          }
        }
        tm.part_busy[tt] += seconds_since(busy0);
      }
    }
  });
  for (std::size_t t = 0; t < static_cast<std::size_t>(nt); ++t)
    for (std::size_t b = 0; b < nbnd; ++b) {
      tm.boundary_contacts[b] += bt[2 * (t * nbnd + b)];
      tm.boundary_reactions[b] += bt[2 * (t * nbnd + b) + 1];
    }

  // 4. Errors of the parts' narrow phases (then nothing was applied); energy partials
  //    in part, boundary and contact order; histories and the boundaries' reactions
  //    (finished, or one call per part with contacts, in part order).
  for (const auto& bs : m.bstate)
    for (const auto& bp : bs.parts) {
      if (bp.error) std::rethrow_exception(bp.error);
      if (bp.apply_error) std::rethrow_exception(bp.apply_error);
    }
  double elastic = 0.0, dissipated = 0.0;
  for (int t = 0; t < nt; ++t) {
    elastic += m.t_elastic[static_cast<std::size_t>(t)];
    dissipated += m.t_dissipated[static_cast<std::size_t>(t)];
  }
  double boundary_power = 0.0;
  for (std::size_t b = 0; b < boundaries_.size(); ++b) {
    auto& bs = m.bstate[b];
    if (energy)
      for (const auto& bp : bs.parts)
        for (const auto& en : bp.energy) {
          elastic += en[0];
          dissipated += en[1];
          boundary_power += en[2];
        }
    bs.last.swap(bs.parts);
    bs.last_bounds.assign(m.part.begin(), m.part.end());
    const auto t0 = StepClock::now();
    if (m.by_range[b]) {
      boundaries_[b]->finish_contact_forces();
    } else {
      for (const auto& bp : bs.last)
        if (!bp.found.empty()) boundaries_[b]->apply_contact_forces(bp.found, bp.force_on_boundary);
    }
    tm.boundary_reactions[b] += seconds_since(t0);
  }
  if (m.parts_without_boundaries)
    for (const auto& bs : m.bstate)
      if (bs.contact_count() > 0) {
        compute_pair_geometry();
        break;
      }
  m.elastic = elastic;
  if (energy) {
    m.dissipated += dissipated;
    m.external_work += boundary_power * dt_;
  }
}

void Engine::evaluate_contact_forces() {
  prepare();
  if (impl_->need_build) {
    update_spheres();
    rebuild_neighbors();
  }
  compute_forces();
}

}  // namespace trackbed::granular
