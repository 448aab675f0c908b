#include "host/app/summary.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <vector>

#include "host/app/columns.hpp"
#include "host/base/errors.hpp"
#include "host/base/files.hpp"
#include "host/setup/simulation.hpp"
#include "host/base/stats.hpp"

namespace spheroshear {

namespace fs = std::filesystem;

namespace {

// The time series of a run directory, column by column.
struct Series {
  std::vector<std::string> names;
  std::vector<std::vector<double>> cols;
  const std::vector<double>& col(const std::string& name, const fs::path& file) const {
    for (std::size_t k = 0; k < names.size(); ++k)
      if (names[k] == name) return cols[k];
    throw InputError(file.string() + ": no column " + name);
  }
};

Series read_series(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw IoError("cannot read " + file.string());
  Series t;
  std::string line;
  std::getline(in, line);
  {
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) t.names.push_back(c);
  }
  t.cols.resize(t.names.size());
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string c;
    std::vector<double> v;
    while (std::getline(ss, c, ',')) v.push_back(c == "nan" ? std::nan("") : std::stod(c));
    if (v.size() != t.names.size()) continue;  // a row torn by a kill
    for (std::size_t k = 0; k < v.size(); ++k) t.cols[k].push_back(v[k]);
  }
  return t;
}

// The columns of a nonzero rank, in rank order.
std::vector<const Column*> ranked(int Column::*rank) {
  std::vector<const Column*> out;
  for (const Column& c : kColumns)
    if (c.*rank > 0) out.push_back(&c);
  std::sort(out.begin(), out.end(), [rank](const Column* a, const Column* b) { return a->*rank < b->*rank; });
  return out;
}

constexpr std::string_view kCos2 = column("nematic_cos2").name, kSin2 = column("nematic_sin2").name;

std::vector<double> slice(const std::vector<double>& v, std::size_t from, std::size_t to) {
  return {v.begin() + static_cast<std::ptrdiff_t>(from), v.begin() + static_cast<std::ptrdiff_t>(to)};
}

}  // namespace

nlohmann::ordered_json summarize_run(const std::string& dir_s, const Scene& scene,
                                     std::optional<double> discard_strain) {
  const fs::path file = fs::path(dir_s) / "timeseries.csv";
  const Series t = read_series(file);
  const std::vector<double>& strain = t.col("strain", file);
  const std::size_t rows = strain.size();
  const bool rods = [&] {
    const auto& c = t.col(std::string(kCos2), file);
    return !c.empty() && std::isfinite(c[0]);
  }();
  // Adaptive runs count accepted steps in `step`; their samples sit exactly
  // on ticks of integrator.dt, which the time column gives back.
  const Schedule sch = make_schedule(scene);
  const bool adaptive = scene.integrator.method == Method::Adaptive;
  const std::vector<double>& step = t.col("step", file);
  const std::vector<double>& time = t.col("time", file);
  auto tick = [&](std::size_t r) {
    return adaptive ? static_cast<double>(std::llround(time[r] / scene.integrator.dt)) : step[r];
  };

  // The steady-state test runs on the whole series, whatever is discarded.
  std::vector<std::string> tested;
  for (const Column* c : ranked(&Column::steady_rank))
    if (rods || !c->rods_only) tested.emplace_back(c->name);
  nlohmann::ordered_json steady;
  steady["test"] = "MSER-5 on the whole series (White 1997); discard_strain is the largest over the observables";
  double suggested = 0;
  bool settled = true;
  nlohmann::ordered_json per = nlohmann::ordered_json::object();
  for (const std::string& name : tested) {
    const Truncation tr = mser_truncation(t.col(name, file));
    const double at = rows == 0 ? 0.0 : strain[std::min<std::size_t>(static_cast<std::size_t>(tr.samples), rows - 1)];
    per[name] = {{"discard_strain", at}, {"settled", tr.settled}};
    suggested = std::max(suggested, at);
    settled = settled && tr.settled;
  }
  steady["discard_strain"] = suggested;
  steady["settled"] = settled;
  steady["observables"] = per;

  const bool automatic = discard_strain && std::isnan(*discard_strain);
  const double discard = automatic ? suggested : discard_strain.value_or(scene.run.discard_strain);
  std::size_t first = 0;
  if (discard_strain) {
    while (first < rows && strain[first] < discard - 1e-9 * std::max(1.0, discard)) ++first;
  } else {
    while (first < rows && tick(first) < static_cast<double>(sch.discard_steps)) ++first;
  }
  const std::size_t used = rows - first, half = first + used / 2;

  auto finite = [](const std::vector<double>& v) {
    std::vector<double> out;
    for (double x : v)
      if (std::isfinite(x)) out.push_back(x);
    return out;
  };
  // JSON has no NaN: a mean or error that cannot be formed is null.
  auto num = [](double x) { return std::isfinite(x) ? nlohmann::ordered_json(x) : nlohmann::ordered_json(nullptr); };
  auto entry = [&num](const MeanError& m) {
    nlohmann::ordered_json j;
    j["mean"] = num(m.mean);
    j["error"] = num(m.error);
    j["samples"] = m.samples;
    j["block_size"] = m.block_size;
    j["plateau"] = m.plateau;
    return j;
  };
  // Each estimator also on the two halves of the steady part: a difference
  // of the halves far beyond the error says the error misses slow drift.
  auto with_halves = [&](nlohmann::ordered_json j, const std::function<MeanError(std::size_t, std::size_t)>& est) {
    j["halves"] = {num(est(first, half).mean), num(est(half, rows).mean)};
    return j;
  };

  nlohmann::ordered_json j;
  j["discard_strain"] = automatic || discard_strain ? discard : scene.run.discard_strain;
  if (automatic) j["discard_from"] = "steady_state";
  j["samples"] = used;
  j["error_method"] =
      "block averaging (Flyvbjerg-Petersen) for means, plateau test of Lee, Needs & Drummond; "
      "jackknife over blocks for S2 and theta2";
  nlohmann::ordered_json obs;
  for (const Column* col : ranked(&Column::mean_rank)) {
    const std::string name(col->name);
    const std::vector<double>& c = t.col(name, file);
    if (col->mean == SummaryMean::Block) {
      auto est = [&](std::size_t a, std::size_t b) { return block_average(finite(slice(c, a, b))); };
      obs[name] = with_halves(entry(est(first, rows)), est);
    } else if (col->mean == SummaryMean::Nematic && rods) {
      // Ensemble nematic order (seed eqs. for S2, theta2): averages over
      // particles and samples of cos 2theta and sin 2theta before magnitude
      // and angle. The jackknife's 32 blocks are independent only when they
      // are longer than the plateau block of both components.
      const std::vector<double>& c2 = t.col(std::string(kCos2), file);
      const std::vector<double>& s2 = t.col(std::string(kSin2), file);
      const MeanError bc = block_average(slice(c2, first, rows)), bs = block_average(slice(s2, first, rows));
      auto ens = [&](std::size_t a, std::size_t b, bool angle) {
        return jackknife({slice(c2, a, b), slice(s2, a, b)}, [angle](const std::vector<double>& m) {
          return angle ? 0.5 * std::atan2(m[1], m[0]) : std::hypot(m[0], m[1]);
        });
      };
      for (const bool angle : {false, true}) {
        MeanError m = ens(first, rows, angle);
        m.plateau = bc.plateau && bs.plateau && std::max(bc.optimal_block, bs.optimal_block) <= m.block_size;
        obs[angle ? "theta2" : "S2"] =
            with_halves(entry(m), [&](std::size_t a, std::size_t b) { return ens(a, b, angle); });
      }
      auto est = [&](std::size_t a, std::size_t b) { return block_average(slice(c, a, b)); };
      obs[name + "_instantaneous"] = with_halves(entry(est(first, rows)), est);
    }
  }
  j["observables"] = obs;
  j["steady_state"] = steady;
  return j;
}

void write_summary(const std::string& dir_s, const Scene& scene) {
  write_text_atomic(fs::path(dir_s) / "summary.json", summarize_run(dir_s, scene).dump(2) + "\n");
}

}  // namespace spheroshear
