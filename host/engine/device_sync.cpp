// The offload backend's copies between host and device (docs/ARCHITECTURE.md,
// "Offload: who owns what"): which arrays kernels write on the device, which
// only the host writes, and the calls that move them. Every function is a
// no-op for the other launchers (Data::dev is null).
#include <stdexcept>

#include "host/engine/engine_data.hpp"

namespace spheroshear::engine_detail {

namespace {

// The arrays of the groups asked for that kernels write on the device.
template <class F>
void for_each_device_written(Engine::Data& d, unsigned groups, F&& f) {
  EngineArrays::each_array(d, [&](const char*, auto& v, ArrayRole r) {
    if (r.device & groups & kOnDeviceAll) f(v);
  });
}

// Arrays only the host writes (shape, storage order, the list, its
// reference, the pair buffer with its NaN slot): uploaded, never downloaded.
template <class F>
void for_each_host_written(Engine::Data& d, F&& f) {
  EngineArrays::each_array(d, [&](const char*, auto& v, ArrayRole r) {
    if (r.device == kHostWritten) f(v);
  });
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
  EngineArrays::each_array(d, [&](const char*, auto& v, ArrayRole r) {
    if (r.device == kDeviceSized) d.dev->resize(v);
  });
  d.device_stale = false;
}

}  // namespace spheroshear::engine_detail
