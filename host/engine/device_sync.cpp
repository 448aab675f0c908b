// The offload backend's copies between host and device (docs/ARCHITECTURE.md,
// "Offload: who owns what"): which arrays kernels write on the device, which
// only the host writes, and the calls that move them. Every function is a
// no-op for the other launchers (Data::dev is null).
#include <stdexcept>

#include "host/engine/engine_data.hpp"

namespace spheroshear::engine_detail {

namespace {

template <class F>
void for_each_device_written(Engine::Data& d, unsigned groups, F&& f) {
  if (groups & kOnDeviceState)
    for (auto* v : {&d.s.x, &d.s.y, &d.s.ux, &d.s.uy, &d.s.theta}) f(*v);
  if (groups & kOnDeviceForces)
    for (auto* v : {&d.fx, &d.fy, &d.tau}) f(*v);
  if (groups & kOnDeviceCrossings) f(d.pair_crossings);
  if (groups & kOnDeviceScratch)
    for (auto* v : {&d.xp, &d.yp, &d.uxp, &d.uyp, &d.k1x, &d.k1y, &d.k1w, &d.bx, &d.by, &d.bux,
                    &d.buy, &d.btheta})
      f(*v);
}

// Arrays only the host writes (shape, storage order, the list, its
// reference, the pair buffer with its NaN slot): uploaded, never downloaded.
template <class F>
void for_each_host_written(Engine::Data& d, F&& f) {
  for (auto* v : {&d.s.radius, &d.s.half_length, &d.s.inv_inertia, &d.ref.x, &d.ref.y, &d.ref.ux,
                  &d.ref.uy, &d.pf_fx, &d.pf_fy, &d.pf_tau, &d.pair_alo, &d.pair_ahi, &d.pair_d,
                  &d.pair_inv_d})
    f(*v);
  for (auto* v : {&d.s.type_id, &d.id, &d.nl_count, &d.nl_list, &d.slot, &d.pair_lo, &d.pair_hi,
                  &d.pair_uncounted})
    f(*v);
}

}  // namespace

// The per-pair crossing counters (host copy, current) into the total; they
// only ever enter as a total. The tally bits stay.
void fold_crossings(Engine::Data& d) {
  for (int& c : d.pair_crossings) {
    if (c & 1) d.crossing_base += c >> 1;
    c &= 1;
  }
}

// Device -> host for the groups asked for that kernels have written: the only
// downloads (sampling, output, checkpoints, and the host's list build).
void sync_host(Engine::Data& d, unsigned groups) {
  const unsigned g = d.host_stale & groups;
  if (!d.dev || !g) return;
  for_each_device_written(d, g, [&](auto& v) { d.dev->download(v); });
  d.host_stale &= ~g;
}

// The host is about to change arrays (a list build, mutable_state): it first
// gets every group back, and everything goes up before the next kernel.
void host_edits(Engine::Data& d) {
  if (!d.dev) return;
  sync_host(d, kOnDeviceAll);
  d.device_stale = true;
}

// Host -> device after host_edits(): every array, since a build may resize
// or reorder any of them (spatial sorting does, at the rebuilds that start a
// step). The adaptive error is written by a kernel before any read, so it is
// only sized.
void sync_device(Engine::Data& d) {
  if (!d.dev || !d.device_stale) return;
  if (d.host_stale) throw std::logic_error("offload: host and device copies both changed");
  for_each_device_written(d, kOnDeviceAll, [&](auto& v) { d.dev->upload(v); });
  for_each_host_written(d, [&](auto& v) { d.dev->upload(v); });
  d.dev->resize(d.err);
  d.device_stale = false;
}

}  // namespace spheroshear::engine_detail
