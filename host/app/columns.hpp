// The columns of timeseries.csv, each declared once: its name, unit and
// meaning (docs/model.md's table of measurements, which tests/unit_columns.cpp
// compares with this one), its value in a sample, and what summary.json
// makes of it. The CSV header and rows (host/app/run.cpp) and the per-column
// entries of summary.json (host/app/summary.cpp) are loops over kColumns.
//
// Here in app, not engine: the values come from the engine's Measurement,
// but the file, its summary and their statistics are the run's.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string_view>

#include "host/engine/engine.hpp"

namespace spheroshear {

// One sample: the measurement and the engine it was taken from.
struct Sample {
  const Measurement& m;
  const Engine& e;
  double n;       // particles
  double volume;  // Lx Ly
};

// What summary.json's "observables" hold of a column.
enum class SummaryMean {
  None,
  Block,    // block average of its finite values, under the column's name
  Nematic,  // S2 and theta2 of the ensemble (jackknife over nematic_cos2 and
            // nematic_sin2), then the block average of the column itself as
            // S2_instantaneous; runs of rods only
};

struct Column {
  std::string_view name;
  std::string_view unit;     // in the units of docs/model.md; 1: a pure number
  std::string_view meaning;  // one line, as docs/model.md's table has it
  double (*value)(const Sample&);
  bool rods_only = false;    // nan in runs of disks (no rotation)
  SummaryMean mean = SummaryMean::None;
  int mean_rank = 0;         // order of the "observables" entries (1, 2, ...)
  int steady_rank = 0;       // order in the MSER-5 steady-state test (1, 2, ...);
                             // 0: not tested. Rods-only columns: runs of rods only.
};

inline constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

// The order is the CSV's. The ranks keep summary.json's keys in the order
// they have always had; a new column takes the next free rank of each.
inline constexpr Column kColumns[] = {
    {"step", "1", "steps taken (adaptive: accepted steps)",
     [](const Sample& s) { return static_cast<double>(s.e.step_count()); }},
    {"strain", "1", "total strain since step 0, step γ̇ dt (adaptive: γ̇ t)",
     [](const Sample& s) { return s.e.strain(); }},
    {"time", "t0", "time since step 0", [](const Sample& s) { return s.e.time(); }},
    {"pressure", "k_e/(2R_s)²", "p = (W_xx + W_yy) / 2V",
     [](const Sample& s) { return (s.m.wxx + s.m.wyy) / (2 * s.volume); }, false, SummaryMean::Block, 1, 1},
    {"sigma_xy", "k_e/(2R_s)²", "σ_xy = −W_xy / V",
     [](const Sample& s) { return -s.m.wxy / s.volume; }, false, SummaryMean::Block, 2},
    {"sigma_yx", "k_e/(2R_s)²",
     "σ_yx = −W_yx / V (differs from σ_xy by the net torque density: Σ τ_i = −(W_xy − W_yx))",
     [](const Sample& s) { return -s.m.wyx / s.volume; }, false, SummaryMean::Block, 3},
    {"energy", "k_e", "elastic energy per particle, (1/N) Σ_pairs U_ij",
     [](const Sample& s) { return s.n > 0 ? s.m.energy / s.n : 0.0; }, false, SummaryMean::Block, 4},
    {"S2", "1", "instantaneous nematic order, the length of (⟨cos 2θ⟩, ⟨sin 2θ⟩)",
     [](const Sample& s) { return std::hypot(s.m.mean_cos2, s.m.mean_sin2); }, true, SummaryMean::Nematic, 8,
     3},
    {"theta2", "rad", "instantaneous nematic director, tan 2θ2 = ⟨sin 2θ⟩/⟨cos 2θ⟩",
     [](const Sample& s) { return 0.5 * std::atan2(s.m.mean_sin2, s.m.mean_cos2); }, true},
    {"omega_over_rate", "1", "(1/N) Σ θ̇_i / γ̇ at the sampled configuration (`nan` unsheared)",
     [](const Sample& s) { return s.e.params().shear_rate > 0 ? s.m.mean_omega / s.e.params().shear_rate : kNan; },
     true, SummaryMean::Block, 7, 6},
    {"Z", "1", "contacts per particle, 2 N_c / N",
     [](const Sample& s) { return s.n > 0 ? 2.0 * static_cast<double>(s.m.contacts) / s.n : 0.0; }, false,
     SummaryMean::Block, 5, 2},
    {"Z_bs_over_Z", "1", "big-small contacts over all contacts (`nan` without contacts)",
     [](const Sample& s) {
       return s.m.contacts > 0 ? static_cast<double>(s.m.contacts_bs) / static_cast<double>(s.m.contacts) : kNan;
     },
     false, SummaryMean::Block, 6},
    {"nematic_cos2", "1", "(1/N) Σ cos 2θ_i", [](const Sample& s) { return s.m.mean_cos2; }, true,
     SummaryMean::None, 0, 4},
    {"nematic_sin2", "1", "(1/N) Σ sin 2θ_i", [](const Sample& s) { return s.m.mean_sin2; }, true,
     SummaryMean::None, 0, 5},
    {"parallel_contacts", "1", "contacts in the parallel-spine branch (Contacts, above)",
     [](const Sample& s) { return static_cast<double>(s.m.parallel_contacts); }},
    {"crossing_events", "1", "crossing-contact evaluations so far, both Heun stages (Contacts, above)",
     [](const Sample& s) { return static_cast<double>(s.e.crossing_events()); }},
    {"neighbor_rebuilds", "1", "Verlet list rebuilds so far",
     [](const Sample& s) { return static_cast<double>(s.e.rebuilds()); }},
};

// The column of a name; in a constant expression a missing name does not compile.
constexpr const Column& column(std::string_view name) {
  for (const Column& c : kColumns)
    if (c.name == name) return c;
  throw std::invalid_argument("no timeseries column of that name");
}

// The value of column c in sample s (nan for a rods-only column in a run of disks).
inline double column_value(const Column& c, const Sample& s) {
  return c.rods_only && !s.e.params().rods ? kNan : c.value(s);
}

namespace detail {
// Ranks 1..k, each once, so that summary.json's order is total.
template <class Rank>
constexpr bool ranks_ok(Rank rank) {
  int k = 0;
  for (const Column& c : kColumns) k += rank(c) > 0;
  for (int r = 1; r <= k; ++r) {
    int hits = 0;
    for (const Column& c : kColumns) hits += rank(c) == r;
    if (hits != 1) return false;
  }
  return true;
}
constexpr bool names_unique() {
  for (std::size_t a = 0; a < std::size(kColumns); ++a)
    for (std::size_t b = a + 1; b < std::size(kColumns); ++b)
      if (kColumns[a].name == kColumns[b].name) return false;
  return true;
}
constexpr bool means_ranked() {
  for (const Column& c : kColumns)
    if ((c.mean == SummaryMean::None) != (c.mean_rank == 0)) return false;
  return true;
}
}  // namespace detail

static_assert(detail::names_unique(), "two timeseries columns of one name");
static_assert(detail::means_ranked(), "a column with a summary mean needs a mean_rank, and only such a column");
static_assert(detail::ranks_ok([](const Column& c) { return c.mean_rank; }),
              "mean_rank: 1, 2, ... each once");
static_assert(detail::ranks_ok([](const Column& c) { return c.steady_rank; }),
              "steady_rank: 1, 2, ... each once");

}  // namespace spheroshear
