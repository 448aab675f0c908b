// The time step: the fixed methods (Euler, Heun) and the adaptive Heun-Euler
// controller as sequences of the kernel table's stages, with the list checks
// between them, the orientation resync and the strain bookkeeping
// (host/engine/engine.hpp has the sequence of one step).
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "host/engine/engine_data.hpp"

namespace spheroshear {

using namespace engine_detail;

namespace {

// u and theta share every increment but round differently; resetting u from
// theta every kResyncEvery steps (by step count, so restarts and sampling do
// not change the schedule) bounds their drift to ~sqrt(1024) roundings.
constexpr std::int64_t kResyncEvery = 1024;

void resync_orientation(Engine::Data& d) {
  d.k->resync(d);
  d.disp_valid = false;
}

// The adaptive step's copy of S(t), and its restore after a rejection: on
// the device for the offload backend (device to device, no host copy).
void save_state(Engine::Data& d) {
  if (d.dev) {
    sync_device(d);
    d.dev->copy(d.bx, d.s.x);
    d.dev->copy(d.by, d.s.y);
    d.dev->copy(d.bux, d.s.ux);
    d.dev->copy(d.buy, d.s.uy);
    d.dev->copy(d.btheta, d.s.theta);
    d.host_stale |= kOnDeviceScratch;
    return;
  }
  d.bx = d.s.x;
  d.by = d.s.y;
  d.bux = d.s.ux;
  d.buy = d.s.uy;
  d.btheta = d.s.theta;
}

void restore_state(Engine::Data& d) {
  if (d.dev) {
    sync_device(d);
    d.dev->copy(d.s.x, d.bx);
    d.dev->copy(d.s.y, d.by);
    d.dev->copy(d.s.ux, d.bux);
    d.dev->copy(d.s.uy, d.buy);
    d.dev->copy(d.s.theta, d.btheta);
    d.host_stale |= kOnDeviceState;
    return;
  }
  d.s.x = d.bx;
  d.s.y = d.by;
  d.s.ux = d.bux;
  d.s.uy = d.buy;
  d.s.theta = d.btheta;
}

// The adaptive Heun-Euler scheme (Method::Adaptive). One call makes one
// accepted step from t towards t_target, never past it, and returns whether
// it landed on t_target (the time is then t_target exactly, not a sum).
//   attempt with h = min(proposal, t_target - t) (h = half the remainder when
//   the proposal would leave a sliver under half a step): the Heun predictor
//   and corrector as in step(), the corrector also writing the local error
//   estimate err_i = (h/2)|k2 - k1| (kernels/integrate.hpp);
//   E = max_i err_i / tolerance (host, index order: thread-count independent);
//   E <= 1 (or h = dt_min): accept; else restore S(t) and retry;
//   next h = h clamp(0.9 E^-1/2, 0.2, 2) (no growth right after a rejection),
//   within [dt_min, dt_max]; a step clipped to land keeps the earlier
//   proposal, so the schedule does not throttle the step size.
// The strain is shear_rate * t, advanced only by accepted steps.
bool adaptive_step(Engine::Data& d, double t_target) {
  const int n = d.s.size();
  const double kSafety = 0.9, kShrink = 0.2, kGrow = 2.0;
  bool rejected_here = false;
  for (;;) {
    const double remaining = t_target - d.t;
    double h = d.h;
    bool land = false;
    if (h >= remaining) {
      h = remaining;
      land = true;
    } else if (h > 0.5 * remaining) {
      h = 0.5 * remaining;
    }
    const double t_next = land ? t_target : d.t + h;
    if (n == 0) {
      d.t = t_next;
      ++d.step;
      return land;
    }
    if (d.p.rods && d.step % kResyncEvery == 0) resync_orientation(d);
    prepare_list(d);
    save_state(d);
    const double strain_next = d.p.shear_rate * t_next;
    const LeesEdwardsBox box_now = d.box_now();
    const LeesEdwardsBox box_next = d.box_of(strain_next);
    d.stage_dt = h;
    double m = d.k->predict_stage(d, box_now, box_next, d.dstrain_of(strain_next));
    if (exceeds_skin(d, m, d.dstrain_of(strain_next))) build_at(d, d.predicted_view(), d.step + 1, t_next);
    m = d.k->correct_stage(d, box_next, d.dstrain_of(strain_next), true);
    d.force_evals += 2;
    // A NaN estimate counts as +inf (ErrorBoundKernel): E = inf, a rejection.
    const double E = d.k->error_max(d) / d.p.tolerance;
    const bool at_floor = h <= d.p.dt_min;
    if (E <= 1 || at_floor) {
      if (!(E <= 1)) ++d.dt_min_accepts;
      double fac = E > 0 ? std::clamp(kSafety / std::sqrt(E), kShrink, kGrow) : kGrow;
      if (rejected_here) fac = std::min(fac, 1.0);
      const double proposal = std::clamp(h * fac, d.p.dt_min, d.p.dt_max);
      const bool clipped = h < d.h;
      d.h = clipped && !rejected_here ? std::max(proposal, d.h) : proposal;
      remember_displacement(d, m, d.step + 1);
      if (d.wraps_of(strain_next) != d.wraps_of(d.strain_now())) d.rebuild_pending = true;
      d.t = t_next;
      ++d.step;
      d.stage_dt = d.p.dt;
      return land;
    }
    // Rejected: S(t) back, a smaller step.
    restore_state(d);
    d.disp_valid = false;
    ++d.rejected;
    rejected_here = true;
    const double fac = std::isfinite(E) ? std::clamp(kSafety / std::sqrt(E), kShrink, 1.0) : kShrink;
    d.h = std::clamp(h * fac, d.p.dt_min, d.p.dt_max);
  }
}

// A fixed step (Euler, Heun): the list at S(t), then `stages` (the force
// evaluations of the method, returning m of S(t + dt)), then the step count
// and a pending rebuild when gamma wraps.
template <class Stages>
void fixed_step(Engine::Data& d, Stages&& stages) {
  if (d.s.size() == 0) {
    ++d.step;
    return;
  }
  if (d.p.rods && d.step % kResyncEvery == 0) resync_orientation(d);
  prepare_list(d);
  const std::int64_t next = d.step + 1;
  const double m = stages(d.box_at(d.step), d.box_at(next), next);
  remember_displacement(d, m, next);
  if (d.wraps_at(next) != d.wraps_at(d.step)) d.rebuild_pending = true;
  ++d.step;
}

// One step of each method (Engine::step, through with_method).
void step_with(Engine::Data& d, EulerMethod) {
  fixed_step(d, [&](const LeesEdwardsBox& box_now, const LeesEdwardsBox& box_next, std::int64_t next) {
    const double m = d.k->euler_stage(d, box_now, box_next, d.dstrain_at(next));
    d.force_evals += 1;
    return m;
  });
}

void step_with(Engine::Data& d, HeunMethod) {
  fixed_step(d, [&](const LeesEdwardsBox& box_now, const LeesEdwardsBox& box_next, std::int64_t next) {
    double m = d.k->predict_stage(d, box_now, box_next, d.dstrain_at(next));
    if (exceeds_skin(d, m, d.dstrain_at(next))) build_at(d, d.predicted_view(), next);
    m = d.k->correct_stage(d, box_next, d.dstrain_at(next), false);
    d.force_evals += 2;
    return m;
  });
}

// One accepted step of the controller's size, never past the next tick.
void step_with(Engine::Data& d, AdaptiveMethod) {
  if (adaptive_step(d, static_cast<double>(d.tick + 1) * d.p.dt)) ++d.tick;
}

}  // namespace

void Engine::step() {
  Data& d = *d_;
  d.take_edits();
  ++d.version;
  with_method(d.p.method, [&](auto method) { step_with(d, method); });
}

void Engine::steps(std::int64_t count) {
  for (std::int64_t i = 0; i < count; ++i) step();
}

void Engine::advance_to(std::int64_t target) {
  Data& d = *d_;
  d.take_edits();
  ++d.version;
  if (!d.adaptive) {
    steps(target - d.step);
    return;
  }
  while (d.tick < target) {
    const double t_target = static_cast<double>(target) * d.p.dt;
    if (adaptive_step(d, t_target)) d.tick = target;
  }
}

std::int64_t Engine::tick() const { return d_->adaptive ? d_->tick : d_->step; }

AdaptiveState Engine::adaptive_state() const {
  const Data& d = *d_;
  return {d.t, d.tick, d.h, d.rejected, d.dt_min_accepts};
}

void Engine::set_adaptive_state(const AdaptiveState& a) {
  Data& d = *d_;
  if (!d.adaptive) throw std::invalid_argument("set_adaptive_state: the engine's method is not adaptive");
  d.t = a.time;
  d.tick = a.tick;
  d.h = std::clamp(a.dt, d.p.dt_min, d.p.dt_max);
  d.rejected = a.rejected;
  d.dt_min_accepts = a.dt_min_accepts;
  d.disp_valid = false;
}

std::int64_t Engine::force_evaluations() const { return d_->force_evals; }

}  // namespace spheroshear
