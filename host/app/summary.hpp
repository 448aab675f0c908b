// summary.json: the steady-state means and errors of a run directory's time
// series (host/base/stats.hpp does the statistics), written at the end of a run
// and recomputed by `spheroshear summarize` from another discarded strain.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "host/scene/scene.hpp"

namespace spheroshear {

// The steady-state summary of a run directory's timeseries.csv: means and
// errors of every observable after the discarded strain (the scene's
// run.discard_strain when not given; NaN: the steady-state test's), each with
// its plateau flag and the means of the two halves, and the MSER-5
// steady-state test of the whole series (docs/analysis.md, "Steady state and slow drift").
nlohmann::ordered_json summarize_run(const std::string& dir, const Scene& scene,
                                     std::optional<double> discard_strain = std::nullopt);

// Recomputes summary.json of a run directory from its timeseries.csv.
void write_summary(const std::string& dir, const Scene& scene);

}  // namespace spheroshear
