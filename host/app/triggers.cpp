#include "host/app/triggers.hpp"

#include <algorithm>
#include <chrono>

#include "host/app/tuning.hpp"

namespace spheroshear {

void StateCache::refresh() {
  const Key k = key();
  if (k == at_) return;
  at_ = k;
  expect_ = have_forces_ = have_measurement_ = have_velocities_ = false;
}

const Measurement& StateCache::measurement() {
  refresh();
  if (!have_measurement_) {
    m_ = e_->measure();
    ++evaluations_;
    have_measurement_ = have_forces_ = true;
  }
  return m_;
}

void StateCache::forces() {
  refresh();
  if (have_forces_) return;
  if (expect_) {
    measurement();
    return;
  }
  e_->compute_forces();
  ++evaluations_;
  have_forces_ = true;
}

const StateCache::Velocities& StateCache::velocities() {
  forces();
  if (!have_velocities_) {
    e_->velocities(v_.vx, v_.vy, v_.w);
    have_velocities_ = true;
  }
  return v_;
}

namespace {

bool on_period(const Trigger& t, std::int64_t tick) { return t.every > 0 && tick % t.every == 0; }

// Fires the triggers `fires` selects, in list order; the first Stop ends it.
template <class Fires>
std::optional<Stop> fire_all(StateCache& cache, const std::vector<Trigger>& triggers, Tick tick, Fires fires) {
  for (const Trigger& t : triggers)
    if (t.measures && fires(t)) cache.expect_measurement();
  for (const Trigger& t : triggers) {
    if (!fires(t)) continue;
    if (std::optional<Stop> s = t.fire(tick)) return s;
  }
  return std::nullopt;
}

}  // namespace

Stop run_triggers(StateCache& cache, const std::vector<Trigger>& triggers, std::int64_t last, bool start,
                  ThreadTuner* tuner) {
  Engine& e = cache.engine();
  if (start) {
    const std::int64_t s = e.tick();
    auto fires = [&](const Trigger& t) {
      return t.at_start == Trigger::Start::Always || (t.at_start == Trigger::Start::OnPeriod && on_period(t, s));
    };
    if (std::optional<Stop> stop = fire_all(cache, triggers, Tick{cache, s, true, s == last, false}, fires)) return *stop;
  }
  auto next = [](std::int64_t step, std::int64_t every) { return (step / every + 1) * every; };
  while (e.tick() < last) {
    const std::int64_t s = e.tick();
    std::int64_t target = std::min(last, s + kChunkSteps);
    for (const Trigger& t : triggers)
      if (t.every > 0) target = std::min(target, next(s, t.every));
    if (tuner) {
      if (tuner->threads() != e.params().threads) e.set_threads(tuner->threads());
      target = std::min(target, s + tuner->max_steps());
    }
    const auto chunk_start = std::chrono::steady_clock::now();
    const std::int64_t steps_before = e.step_count();
    e.advance_to(target);
    if (tuner)
      tuner->record(e.step_count() - steps_before,
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - chunk_start).count(),
                    e.step_count());
    const bool is_last = target == last;
    auto fires = [&](const Trigger& t) { return t.each_chunk || on_period(t, target) || (is_last && t.at_last); };
    if (std::optional<Stop> stop = fire_all(cache, triggers, Tick{cache, target, false, is_last, false}, fires))
      return *stop;
  }
  auto done = [](const Trigger& t) { return t.at_done; };
  if (std::optional<Stop> stop = fire_all(cache, triggers, Tick{cache, e.tick(), false, true, true}, done)) return *stop;
  return Stop{};
}

}  // namespace spheroshear
