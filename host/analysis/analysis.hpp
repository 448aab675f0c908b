// Analysis of sheared configurations: the observables of the seed paper
// (Marschall & Teitel, Secs. III-V), computed from frames one at a time.
//
// An Analyzer accumulates frames (GsdFrame values: positions, angles, box
// with the Lees-Edwards tilt, optional velocities) and turns the sums into
// tidy tables on request. It never touches a file while accumulating, so the
// run loop can feed it online exactly as `spheroshear analyze` feeds it from
// trajectory.gsd. Memory is bounded for any run length: correlations live in
// fixed-size sums (cuts along a fan of directions, so that x' and y' can follow
// the ensemble director, known only at the end), and error bars come from at most 64 contiguous blocks of
// frames whose size doubles as the run grows. Pair correlations visit only
// pairs within the search reach through a Lees-Edwards cell list, O(N) per
// frame. docs/analysis.md gives every definition, file, column and error method.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "host/io/gsd.hpp"
#include "host/scene/observables.hpp"  // analysis_observables(): the names of what an Analyzer computes

namespace spheroshear {

struct Scene;

struct AnalysisOptions {
  std::vector<std::string> what;  // observables to compute; empty = all of them
  double from_strain = 0;         // ensemble averages use frames with strain >= this
  double bin_width = 0.2;         // C_n bins and the sample spacing of every cut (units of 2R_s)
  double window = 0.5;            // width of the square window function Delta(r) (units of 2R_s)
  double r_max = 0;               // largest |r| of maps and cuts; 0 = min(30, L/2 - margin)
  double strip_width = 1.0;       // flow profile strips (units of 2R_s)
  double strain_window = 5.0;     // Delta gamma of flow-profile windows and strain_windows
  int grid = 12;                  // nematic_field: grid x grid cells
  int theta_bins = 90;            // P(theta) bins over (-pi/2, pi/2]
  // Cuts are accumulated along director_bins directions phi_m = m pi / bins,
  // m = 0..bins-1 (even, >= 2; x is m = 0, y is m = bins/2). At results() the
  // x' cut is the direction nearest the director angle, y' the one at +pi/2.
  int director_bins = 180;
  // Angle of the x' axis. Unset: the ensemble theta2 of the frames used, from
  // the accumulated sums of cos 2theta and sin 2theta (online and offline alike).
  std::optional<double> director;
  bool brute_force_pairs = false;  // O(N^2) pair loop: the reference the tests compare with
};

// What an Analyzer needs to know about the system beyond the frames.
struct AnalysisSystem {
  double shear_rate = 0;  // gamma dot (1/t0)
  bool rods = true;       // false for disks (alpha = 0): no orientational observables
};

AnalysisSystem analysis_system(const Scene& scene);
// Options with the scene's defaults: from_strain = run.discard_strain and
// the seed's bin widths (0.1 for alpha < 1, 0.2 otherwise).
AnalysisOptions default_analysis_options(const Scene& scene);
// Options of the online analysis from the scene's [sample] section:
// observables ("all" -> every observable), from_strain (unset ->
// run.discard_strain), bin width, window, strip width, strain window, grid.
// The director stays unset: x' and y' follow the ensemble theta2, as offline.
AnalysisOptions sample_analysis_options(const Scene& scene);

// A tidy table: named columns of equal length, numeric or text.
struct Table {
  struct Column {
    std::string name;
    std::vector<double> num;
    std::vector<std::string> text;
    bool is_text = false;
  };
  std::vector<Column> columns;

  const Column& col(const std::string& name) const;  // throws std::out_of_range
  std::size_t rows() const;
  std::string to_csv() const;
};

struct AnalysisResults {
  std::map<std::string, Table> tables;  // file stem -> table
  nlohmann::ordered_json summary;        // becomes analysis/summary.json
};

class Analyzer {
 public:
  Analyzer(AnalysisOptions options, AnalysisSystem system);
  ~Analyzer();
  Analyzer(const Analyzer&) = delete;
  Analyzer& operator=(const Analyzer&) = delete;

  // Frames need log scalar "strain"; extras "velocity" (2 columns) and
  // "angular_velocity" where the chosen observables use them. Throws
  // InputError naming what is missing or inconsistent (N or box changed).
  void add_frame(const GsdFrame& frame);
  std::int64_t frames() const;
  AnalysisResults results() const;
  // Everything accumulated so far (block sums, counts, per-frame rows and
  // field cells, flow windows) with an echo of the options and
  // the system, as a binary blob with a checksum. restore_state() on a fresh
  // Analyzer built with the same options and system continues exactly:
  // frames 1..k, save, restore, frames k+1..n give results() bitwise equal
  // to frames 1..n. Throws InputError for a blob from other options or
  // system, from another format version, truncated or corrupt; on a throw
  // the Analyzer is unchanged.
  std::string save_state() const;
  void restore_state(const std::string& blob);
  // write_results(results(), dir).
  void write(const std::string& dir) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Writes dir/<name>.csv for every table and dir/summary.json (creates dir).
// Returns the paths written. Throws IoError.
std::vector<std::string> write_results(const AnalysisResults& results, const std::string& dir);

// Averages of timeseries columns (by name) over strain windows
// [k dgamma, (k+1) dgamma): one row per window with mean and block-averaging
// error of each column. Columns absent from `names` are skipped.
Table strain_window_table(const std::vector<std::string>& names, const std::vector<std::vector<double>>& cols,
                          double dgamma, const std::vector<std::string>& wanted);

// Weighted least-squares fit C = A exp(-r / xi) to points with C > 0
// (log-linear; weights 1/sigma_lnC^2 when all errors are finite and > 0,
// otherwise unweighted). Errors from the covariance, scaled by the reduced
// chi^2 when it exceeds 1.
struct ExpFit {
  bool ok = false;
  double xi = 0, xi_err = 0, amplitude = 0, amplitude_err = 0, chi2_red = 0;
  int points = 0;
  std::string note;
};
ExpFit fit_exponential(const std::vector<double>& r, const std::vector<double>& c, const std::vector<double>& err);

// Peaks whose heights trace the decay of a correlation cut: local maxima over
// +-`neighborhood` samples at r >= r_min, each lower than the one before,
// positive and (when errors are known) above twice their error; the list
// stops at the first peak that fails. Returns sample indices.
std::vector<std::size_t> envelope_peaks(const std::vector<double>& r, const std::vector<double>& c,
                                        const std::vector<double>& err, double r_min, int neighborhood);

// Oscillation test of a correlation cut over r >= r_min, up to its last point
// with |C| >= z err (beyond it the cut is noise): the turning points of the
// curve where it falls (rises) by more than z sqrt(err_a^2 + err_b^2) from a
// running maximum (minimum). `minima` counts those minima that follow a
// maximum above z err and either precede another such maximum or lie below
// -z err; r_last_maximum is the last maximum above z err (nan if none);
// rises_first: the first turning point is a minimum (the cut rises from
// r_min, as from the core of C_n). Unknown (non-finite) errors count as zero.
struct Oscillation {
  int minima = 0;
  double r_last_maximum = std::numeric_limits<double>::quiet_NaN();
  bool rises_first = false;
};
Oscillation oscillation_test(const std::vector<double>& r, const std::vector<double>& c,
                             const std::vector<double>& err, double r_min, double z = 4.0);

// Weighted nonlinear least squares of C = A exp(-r / xi) to the points as
// they are (weights 1/err^2 when all errors are finite and > 0, otherwise
// unweighted), started from the log-linear fit. Errors from the covariance,
// scaled as in fit_exponential.
ExpFit fit_exponential_direct(const std::vector<double>& r, const std::vector<double>& c,
                              const std::vector<double>& err);

// A correlation length of one cut, with the choice of method: a cut with at
// least two minima in its oscillation_test oscillates and is fitted by its
// envelope_peaks up to its last significant maximum (method "peaks"); one
// without any, that does not rise first, decays monotonically and is fitted
// directly (method "direct") from its maximum at r >= r_min up to, not
// including, the first sample where C <= 2 err, with samples `spacing` apart
// (independent windows); the others (one minimum, or none after a rise) are
// neither and get no length (method "peaks"). fit.ok is false, with
// fit.note saying why, for too few points, no decay, a relative error of xi
// above 1/2, or xi longer than the fit range.
struct CorrelationLength {
  std::string method;               // "peaks" or "direct"
  int minima = 0;                   // oscillation_test(...).minima
  std::vector<std::size_t> points;  // indices of the samples fitted
  double r_first = 0, r_last = 0;   // fit range (nan without points)
  ExpFit fit;
};
CorrelationLength fit_correlation_length(const std::vector<double>& r, const std::vector<double>& c,
                                         const std::vector<double>& err, double r_min, int neighborhood,
                                         double spacing);

// Offline driver behind `spheroshear analyze`: reads RUN_DIR/scene.toml,
// trajectory.gsd (and timeseries.csv for strain_windows), writes
// RUN_DIR/analysis/. Unset options take the scene's defaults. Returns the
// files written. Throws InputError (bad request, missing data) or IoError.
struct AnalyzeRequest {
  std::string run_dir;
  std::vector<std::string> what;  // empty or {"all"} = all
  std::optional<double> from_strain, bin_width, window, r_max, strip_width, strain_window;
  std::optional<int> grid;
  bool quiet = false;
};
std::vector<std::string> analyze_run(const AnalyzeRequest& request);

}  // namespace spheroshear
