#include "host/app/tuning.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

namespace spheroshear {

std::vector<int> thread_candidates(int cores) {
  std::vector<int> c;
  for (int t = std::max(1, cores); t >= 1; t /= 2) c.push_back(t);
  if (c.back() != 1) c.push_back(1);
  std::reverse(c.begin(), c.end());
  return c;
}

ThreadTuner::ThreadTuner(ThreadTuning t) : t_(std::move(t)) {
  if (t_.candidates.empty()) throw std::invalid_argument("ThreadTuner: no candidates");
  for (int c : t_.candidates)
    if (c < 1) throw std::invalid_argument("ThreadTuner: a candidate below 1 thread");
  if (t_.rounds < 1 || !(t_.trial_seconds > 0) || !(t_.retune_seconds > 0))
    throw std::invalid_argument("ThreadTuner: rounds, trial_seconds and retune_seconds must be positive");
  chosen_ = t_.candidates.back();
  samples_.resize(t_.candidates.size());
  if (t_.candidates.size() == 1) trial_ = -1;  // nothing to choose
}

int ThreadTuner::candidate_at(int k) const {
  const int nc = static_cast<int>(t_.candidates.size());
  return (k % nc + k / nc) % nc;  // round r visits the candidates rotated by r
}

int ThreadTuner::threads() const {
  if (!warm_ || trial_ < 0) return chosen_;
  return t_.candidates[candidate_at(trial_)];
}

std::int64_t ThreadTuner::max_steps() const {
  if (step_seconds_.empty()) return kWarmupSteps;
  const double span = trial_ >= 0 ? t_.trial_seconds - trial_seconds_ : t_.retune_seconds - since_;
  // This count's latest step time, else any count's.
  const auto it = step_seconds_.find(threads());
  const double step = it != step_seconds_.end() ? it->second : last_step_seconds_;
  return std::max<std::int64_t>(1, std::llround(std::min(1e12, span / step)));
}

void ThreadTuner::record(std::int64_t steps, double seconds) {
  if (steps <= 0) return;
  const int used = threads();
  steps_[used] += steps;
  const double per_step = seconds / static_cast<double>(steps);
  if (std::isfinite(per_step) && per_step > 0) step_seconds_[used] = last_step_seconds_ = per_step;
  if (!warm_) {
    warm_ = true;
    return;
  }
  if (trial_ < 0) {
    if (t_.candidates.size() == 1) return;
    since_ += seconds;
    if (since_ >= t_.retune_seconds) {
      since_ = 0;
      trial_ = 0;
      for (auto& v : samples_) v.clear();
    }
    return;
  }
  // A trial may span several chunks (the time loop also ends chunks at
  // samples and checkpoints); it ends once it has run ~trial_seconds.
  trial_steps_ += steps;
  trial_seconds_ += seconds;
  if (trial_seconds_ < 0.99 * t_.trial_seconds) return;
  samples_[candidate_at(trial_)].push_back(trial_seconds_ / static_cast<double>(trial_steps_));
  trial_steps_ = 0;
  trial_seconds_ = 0;
  if (++trial_ == t_.rounds * static_cast<int>(t_.candidates.size())) finish_trials();
}

void ThreadTuner::finish_trials() {
  double best = 0;
  int best_k = -1;
  for (std::size_t k = 0; k < t_.candidates.size(); ++k) {
    std::vector<double> v = samples_[k];
    std::sort(v.begin(), v.end());
    const double med = v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
    last_us_[t_.candidates[k]] = 1e6 * med;
    // Strictly faster, or as fast with fewer threads.
    const bool better = best_k < 0 || med < best ||
                        (med == best && t_.candidates[k] < t_.candidates[static_cast<std::size_t>(best_k)]);
    if (better) {
      best = med;
      best_k = static_cast<int>(k);
    }
  }
  chosen_ = t_.candidates[static_cast<std::size_t>(best_k)];
  ++phases_;
  trial_ = -1;
}

ThreadTuner::Report ThreadTuner::report() const {
  return {t_.candidates, phases_, steps_, last_us_, chosen_};
}

}  // namespace spheroshear
