#include "host/app/tuning.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string_view>
#include <utility>

#include "host/base/errors.hpp"

namespace spheroshear {

namespace {

std::vector<std::string_view> split(std::string_view s, char sep) {
  std::vector<std::string_view> parts;
  for (std::size_t at = 0;;) {
    const std::size_t end = s.find(sep, at);
    parts.push_back(s.substr(at, end == std::string_view::npos ? std::string_view::npos : end - at));
    if (end == std::string_view::npos) return parts;
    at = end + 1;
  }
}

template <class T>
bool parse_number(std::string_view v, T& out) {
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
  return ec == std::errc() && end == v.data() + v.size();
}

}  // namespace

std::vector<SlowdownRule> parse_slowdown_rules(const std::string& spec) {
  std::vector<SlowdownRule> rules;
  for (std::string_view text : split(spec, ';')) {
    if (text.empty()) continue;
    auto bad = [&](const std::string& why) {
      return InputError(std::string(kInjectSlowdownVariable) + "=" + spec + ": rule '" + std::string(text) +
                        "': " + why + " (expected threads=T and factor=F or us_per_step=U, optionally "
                        "after_step=K and until_step=K, separated by ','; rules separated by ';')");
    };
    SlowdownRule r;
    bool has_threads = false;
    for (std::string_view field : split(text, ',')) {
      const std::size_t eq = field.find('=');
      if (eq == std::string_view::npos) throw bad("field '" + std::string(field) + "' is not key=value");
      const std::string k(field.substr(0, eq));
      const std::string_view value = field.substr(eq + 1);
      bool ok = false;
      const char* want = "an integer >= 0";
      if (k == "threads") {
        ok = parse_number(value, r.threads) && r.threads >= 1;
        want = "an integer >= 1";
        has_threads = true;
      } else if (k == "factor" || k == "us_per_step") {
        double& v = k == "factor" ? r.factor : r.us_per_step;
        ok = parse_number(value, v) && std::isfinite(v) && v > 0;
        want = "a number > 0";
      } else if (k == "after_step") {
        ok = parse_number(value, r.after_step) && r.after_step >= 0;
      } else if (k == "until_step") {
        ok = parse_number(value, r.until_step) && r.until_step >= 0;
      } else {
        throw bad("unknown key '" + k + "'");
      }
      if (!ok) throw bad(k + " = '" + std::string(value) + "': must be " + want);
    }
    if (!has_threads) throw bad("no threads");
    if ((r.factor > 0) == (r.us_per_step > 0)) throw bad("needs one of factor and us_per_step");
    rules.push_back(r);
  }
  return rules;
}

std::vector<SlowdownRule> slowdown_rules_from_env() {
  const char* v = std::getenv(kInjectSlowdownVariable);
  return v ? parse_slowdown_rules(v) : std::vector<SlowdownRule>{};
}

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
  if (!(t_.slowdown > 1) || t_.slow_windows < 1 || t_.window_chunks < 1)
    throw std::invalid_argument("ThreadTuner: slowdown must exceed 1, slow_windows and window_chunks be positive");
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

bool ThreadTuner::watching() const { return trial_ < 0 && last_us_.count(chosen_) > 0; }

std::int64_t ThreadTuner::max_steps() const {
  if (step_seconds_.empty()) return kWarmupSteps;
  double span = trial_ >= 0 ? t_.trial_seconds - window_seconds_ : t_.retune_seconds - since_;
  // Trials and watch windows in window_chunks parts: a chunk is sized from
  // the count's latest step time, so where that count has since slowed down
  // k-fold its first chunk takes k parts, not k whole trials or windows.
  if (trial_ >= 0 || watching())
    span = std::min({span, t_.trial_seconds / t_.window_chunks, t_.trial_seconds - window_seconds_});
  // This count's latest step time, else any count's.
  const auto it = step_seconds_.find(threads());
  const double step = it != step_seconds_.end() ? it->second : last_step_seconds_;
  return std::max<std::int64_t>(1, std::llround(std::min(1e12, span / step)));
}

void ThreadTuner::record(std::int64_t steps, double seconds, std::int64_t end_step) {
  if (steps <= 0) return;
  const int used = threads();
  step_ = end_step >= 0 ? end_step : step_ + steps;
  for (const SlowdownRule& r : t_.injected)
    if (r.threads == used && step_ > r.after_step && step_ <= r.until_step)
      seconds = r.us_per_step > 0 ? 1e-6 * r.us_per_step * static_cast<double>(steps) : seconds * r.factor;
  steps_[used] += steps;
  const double per_step = seconds / static_cast<double>(steps);
  if (std::isfinite(per_step) && per_step > 0) step_seconds_[used] = last_step_seconds_ = per_step;
  if (!warm_) {
    warm_ = true;
    if (trial_ == 0) begin_trials("start");
    return;
  }
  if (trial_ < 0) {
    if (t_.candidates.size() == 1) return;
    since_ += seconds;
    if (watching()) {
      window_steps_ += steps;
      window_seconds_ += seconds;
      if (window_seconds_ >= 0.99 * t_.trial_seconds) {
        const double us = 1e6 * window_seconds_ / static_cast<double>(window_steps_);
        window_steps_ = 0;
        window_seconds_ = 0;
        if (us > t_.slowdown * last_us_.at(chosen_)) {
          slow_us_.push_back(us);
          if (static_cast<int>(slow_us_.size()) >= t_.slow_windows) {
            begin_trials("slowdown");
            return;
          }
        } else {
          slow_us_.clear();
        }
      }
    }
    // A slowdown under judgement decides first: the period waits for its
    // next window, so a drop that comes at the end of a period is named.
    if (since_ >= t_.retune_seconds && slow_us_.empty()) begin_trials("period");
    return;
  }
  // A trial may span several chunks (the time loop also ends chunks at
  // samples and checkpoints); it ends once it has run ~trial_seconds.
  window_steps_ += steps;
  window_seconds_ += seconds;
  if (window_seconds_ < 0.99 * t_.trial_seconds) return;
  samples_[candidate_at(trial_)].push_back(window_seconds_ / static_cast<double>(window_steps_));
  window_steps_ = 0;
  window_seconds_ = 0;
  if (++trial_ == t_.rounds * static_cast<int>(t_.candidates.size())) finish_trials();
}

void ThreadTuner::begin_trials(const char* reason) {
  Retune r;
  r.step = step_;
  r.reason = reason;
  r.threads_before = chosen_;
  if (r.reason == "period") r.stepping_seconds = since_;
  if (r.reason == "slowdown") {
    r.reference_us_per_step = last_us_.at(chosen_);
    r.slow_us_per_step = slow_us_;
  }
  if (log_.size() == kMaxLogged) {
    log_.pop_front();
    ++dropped_;
  }
  log_.push_back(std::move(r));
  trial_ = 0;
  since_ = 0;
  window_steps_ = 0;
  window_seconds_ = 0;
  slow_us_.clear();
  for (auto& v : samples_) v.clear();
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
  Retune& r = log_.back();
  r.trial_us_per_step = last_us_;
  r.decided_step = step_;
  r.chosen = chosen_;
}

ThreadTuner::Report ThreadTuner::report() const {
  return {t_.candidates, phases_, steps_, last_us_, chosen_, {log_.begin(), log_.end()}, dropped_};
}

}  // namespace spheroshear
