// The Engine's public state outside the time loop: forces and samples of
// the current state (compute_forces, measure, velocities), the thread count,
// and the accessors, which return particle order (the storage is in cell
// order) and on the offload backend first bring the arrays they read back
// from the device.
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "host/engine/engine.hpp"
#include "host/engine/engine_data.hpp"

namespace spheroshear {

using namespace engine_detail;

void Engine::compute_forces() {
  Data& d = *d_;
  d.take_edits();
  ++d.version;
  if (d.s.size() == 0) return;
  prepare();
  // Outside the time loop: the forces kernel does not count crossing events.
  d.k->forces(d, d.current_view(), d.box_now());
}

Measurement Engine::measure() {
  Data& d = *d_;
  d.take_edits();
  ++d.version;
  Measurement m;
  const int n = d.s.size();
  if (n == 0) return m;
  prepare();
  MeasureSums<HostArray> h;
  MeasureView out;
  MeasureView::each([&](auto& v, auto*& to) {
    v.assign(n, 0);
    to = v.data();
  }, h, out);
  d.k->measure(d, out);
  // Particle order: totals independent of storage order. An integer field
  // counts each pair at both partners.
  MeasureView::each([&](auto& total, const auto& v) {
    for (int j = 0; j < n; ++j) total += v[d.at[j]];
    if constexpr (std::is_integral_v<std::decay_t<decltype(total)>>) total /= 2;
  }, m, h);
  // Fold the per-pair crossing counters into the total so they never
  // overflow (offload: down, folded, the zeros back up: a sample's copy).
  sync_host(d, kOnDeviceCrossings);
  fold_crossings(d);
  if (d.dev) d.dev->upload(d.pair_crossings);
  // Angular velocity of the current state needs its forces (not counted as
  // crossing events).
  d.k->forces(d, d.current_view(), d.box_now());
  std::vector<double> vx, vy, w;
  velocities(vx, vy, w);  // particle order; offload: brings the state and forces to the host
  for (int j = 0; j < n; ++j) {
    const int i = d.at[j];
    m.mean_omega += w[j];
    const double c = d.s.ux[i] * d.s.ux[i] - d.s.uy[i] * d.s.uy[i];
    const double s = 2 * d.s.ux[i] * d.s.uy[i];
    m.mean_cos2 += c;
    m.mean_sin2 += s;
  }
  m.mean_omega /= n;
  m.mean_cos2 /= n;
  m.mean_sin2 /= n;
  return m;
}

void Engine::velocities(std::vector<double>& vx, std::vector<double>& vy,
                        std::vector<double>& w) const {
  sync_host(*d_, kOnDeviceState | kOnDeviceForces);
  d_->take_edits();
  const Data& d = *d_;
  const int n = d.s.size();
  std::vector<double> ix(n), iy(n), iw(n);  // index order
  d.k->velocities(d, ix.data(), iy.data(), iw.data());
  d.to_particle_order(ix, vx);
  d.to_particle_order(iy, vy);
  d.to_particle_order(iw, w);
}

void Engine::set_threads(int threads) {
  Data& d = *d_;
  if (threads < 1 || d.p.threads < 1 || d.p.backend != Backend::OpenMP)
    throw std::invalid_argument("Engine::set_threads: only between OpenMP thread counts >= 1 (threads " +
                                std::to_string(d.p.threads) + " -> " + std::to_string(threads) + ", backend " +
                                to_string(d.p.backend) + ")");
  if (threads == d.p.threads) return;
  d.p.threads = threads;
  d.make_team();
  d.k->relayout(d);
}

const EngineParams& Engine::params() const { return d_->p; }
const ParticleState& Engine::state() const {
  sync_host(*d_, kOnDeviceState);
  d_->publish_state();
  return d_->pub;
}
ParticleState& Engine::mutable_state() {
  Data& d = *d_;
  host_edits(d);  // offload: everything down; the edits go up before the next kernel
  d.publish_state();
  d.pub_edit = true;  // the caller may move particles: stored back before the next use
  d.disp_valid = false;
  return d.pub;
}
std::int64_t Engine::step_count() const { return d_->step; }
double Engine::strain() const { return d_->strain_now(); }
double Engine::gamma() const { return d_->gamma_of(d_->strain_now()); }
double Engine::gamma_at(std::int64_t s) const { return d_->gamma_at(s); }
double Engine::time() const {
  return d_->adaptive ? d_->t : static_cast<double>(d_->step) * d_->p.dt;
}
std::int64_t Engine::rebuilds() const { return d_->rebuild_count; }
void Engine::set_rebuilds(std::int64_t n) { d_->rebuild_count = n; }

std::int64_t Engine::crossing_events() const {
  sync_host(*d_, kOnDeviceCrossings);
  std::int64_t c = d_->crossing_base;
  for (int v : d_->pair_crossings) c += v & 1 ? v >> 1 : 0;
  return c;
}
void Engine::set_crossing_events(std::int64_t n) {
  sync_host(*d_, kOnDeviceCrossings);
  for (int& v : d_->pair_crossings) v &= 1;  // the tallies stay
  if (d_->dev) d_->dev->upload(d_->pair_crossings);
  d_->crossing_base = n;
}

const std::vector<double>& Engine::forces_x() const {
  sync_host(*d_, kOnDeviceForces);
  d_->publish_forces();
  return d_->pub_fx;
}
const std::vector<double>& Engine::forces_y() const {
  sync_host(*d_, kOnDeviceForces);
  d_->publish_forces();
  return d_->pub_fy;
}
const std::vector<double>& Engine::torques() const {
  sync_host(*d_, kOnDeviceForces);
  d_->publish_forces();
  return d_->pub_tau;
}

}  // namespace spheroshear
