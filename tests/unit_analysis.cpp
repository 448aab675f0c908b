// The analysis against configurations whose answer is known: aligned rods,
// an affine velocity field, square and rotated lattices, uncorrelated
// velocities; the O(N) pair search against the O(N^2) reference; the fit;
// and the command line end to end (run, analyze, plot).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "cli_support.hpp"
#include "host/analysis/analysis.hpp"
#include "host/base/errors.hpp"
#include "host/scene/scene.hpp"

using namespace spheroshear;
namespace fs = std::filesystem;

namespace {

constexpr double kPi = std::numbers::pi;

GsdFrame make_frame(double lx, double ly, double gamma, double strain, std::vector<double> x, std::vector<double> y,
                    std::vector<double> theta) {
  GsdFrame f;
  f.lx = lx;
  f.ly = ly;
  f.xy = gamma;
  f.x = std::move(x);
  f.y = std::move(y);
  f.theta = std::move(theta);
  f.type_id.assign(f.x.size(), 0);
  f.types = {"rod"};
  f.type_radius = {0.5};
  f.type_half_length = {2.0};
  f.log_scalars = {{"strain", strain}, {"time", strain}};
  return f;
}

// Value of `value` on `axis` at the cut sample nearest r.
double cut_at(const Table& t, const std::string& axis, double r, const std::string& value) {
  double best = 1e300, v = std::nan("");
  for (std::size_t k = 0; k < t.rows(); ++k)
    if (t.col("axis").text[k] == axis && std::abs(t.col("r_over_2Rs").num[k] - r) < best) {
      best = std::abs(t.col("r_over_2Rs").num[k] - r);
      v = t.col(value).num[k];
    }
  return v;
}

// Points of the lattice spanned by s (2, 1) and s (-1, 2) in a box of side
// 5 s k: the integer points with 2X + Y divisible by 5, scaled by s.
void rotated_lattice(int k, double s, std::vector<double>& x, std::vector<double>& y) {
  for (int X = 0; X < 5 * k; ++X)
    for (int Y = 0; Y < 5 * k; ++Y)
      if ((2 * X + Y) % 5 == 0) {
        x.push_back(s * X);
        y.push_back(s * Y);
      }
}

}  // namespace

TEST(Analysis, AlignedRodsGiveS2OneAndTheirAngle) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0, 20);
  const double angle = 0.4;
  std::vector<double> x, y, th;
  for (int i = 0; i < 60; ++i) {
    x.push_back(u(rng));
    y.push_back(u(rng));
    th.push_back(angle + (i % 3 - 1) * kPi);  // head-tail equivalent copies
  }
  AnalysisOptions o;
  o.what = {"orientation"};
  Analyzer an(o, {0.01, true});
  for (int f = 0; f < 3; ++f) an.add_frame(make_frame(20, 20, 0, f, x, y, th));
  const AnalysisResults r = an.results();
  const auto& ori = r.summary["observables"]["orientation"];
  EXPECT_NEAR(ori["S2"]["mean"].get<double>(), 1.0, 1e-12);
  EXPECT_NEAR(ori["theta2_rad"]["mean"].get<double>(), angle, 1e-12);
  const Table& p = r.tables.at("orientation_distribution");
  double integral = 0, peak_theta = 0, peak = 0;
  const double dth = kPi / static_cast<double>(p.rows());
  for (std::size_t k = 0; k < p.rows(); ++k) {
    integral += p.col("P_per_rad").num[k] * dth;
    if (p.col("P_per_rad").num[k] > peak) {
      peak = p.col("P_per_rad").num[k];
      peak_theta = p.col("theta_rad").num[k];
    }
  }
  EXPECT_NEAR(integral, 1.0, 1e-12);
  EXPECT_NEAR(peak, 1.0 / dth, 1e-9);  // every rod in one bin
  EXPECT_NEAR(peak_theta, angle, dth / 2);
  for (double s : r.tables.at("orientation_frames").col("S2").num) EXPECT_NEAR(s, 1.0, 1e-12);
}

TEST(Analysis, AffineVelocityGivesExactlyLinearProfile) {
  // Two rows per strip, placed symmetrically about the strip centre so the
  // strip mean of y is the centre itself.
  const double l = 12, rate = 0.02;
  std::vector<double> x, y, th, v;
  for (int s = 0; s < 12; ++s)
    for (double off : {0.25, 0.75})
      for (int c = 0; c < 6; ++c) {
        x.push_back(2.0 * c + off);
        y.push_back(s + off);
        th.push_back(0.1 * c);
      }
  for (double yi : y) {
    v.push_back(rate * yi);
    v.push_back(0.0);
  }
  AnalysisOptions o;
  o.what = {"flow_profile"};
  o.strain_window = 1.0;
  Analyzer an(o, {rate, true});
  for (int f = 0; f < 4; ++f) {
    GsdFrame fr = make_frame(l, l, 0.05 * f, 0.6 * f, x, y, th);
    fr.extras = {{"velocity", v}};
    an.add_frame(fr);
  }
  const AnalysisResults res = an.results();
  const Table& t = res.tables.at("flow_profile");
  ASSERT_GT(t.rows(), 12u);
  int all_rows = 0;
  for (std::size_t k = 0; k < t.rows(); ++k) {
    EXPECT_NEAR(t.col("vx_over_rate").num[k], t.col("affine_vx_over_rate").num[k], 1e-12) << k;
    EXPECT_NEAR(t.col("affine_vx_over_rate").num[k], t.col("y_over_2Rs").num[k], 1e-12);
    all_rows += t.col("window").text[k] == "all";
  }
  EXPECT_EQ(all_rows, 12);
}

TEST(Analysis, SquareLatticeGivesDensityPeaksAtTheSpacing) {
  const double a = 1.2, l = 16 * a, h = 0.1;
  std::vector<double> x, y, th;
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j) {
      x.push_back(i * a);
      y.push_back(j * a);
      th.push_back(0.0);
    }
  AnalysisOptions o;
  o.what = {"density_correlation"};
  o.bin_width = h;
  Analyzer an(o, {0.01, true});
  an.add_frame(make_frame(l, l, 0, 0, x, y, th));
  const AnalysisResults r = an.results();
  const Table& t = r.tables.at("density_correlation_cuts");
  const double n0 = 1 / (a * a);
  for (const char* axis : {"x", "y", "x_prime", "y_prime"}) {
    // One neighbour per particle in each bin at m a: C = 1 / (n0 h^2) - 1.
    for (int m = 1; m <= 3; ++m) EXPECT_NEAR(cut_at(t, axis, m * a, "C_n"), 1 / (n0 * h * h) - 1, 1e-9) << axis;
    EXPECT_EQ(cut_at(t, axis, 0.5 * a, "C_n"), -1.0) << axis;
    EXPECT_EQ(cut_at(t, axis, 1.5 * a, "C_n"), -1.0) << axis;
  }
  // The map has the same peaks, on both axes and on the diagonal.
  const Table& m = r.tables.at("density_correlation_map");
  int peaks = 0;
  for (std::size_t k = 0; k < m.rows(); ++k)
    if (m.col("C_n").num[k] > 0) {
      ++peaks;
      EXPECT_NEAR(std::remainder(m.col("x_over_2Rs").num[k], a), 0, 1e-9);
      EXPECT_NEAR(std::remainder(m.col("y_over_2Rs").num[k], a), 0, 1e-9);
    }
  EXPECT_GT(peaks, 40);
  // Rows of the lattice: the transverse correlation peaks at multiples of a.
  const Table& tr = r.tables.at("density_transverse");
  EXPECT_GT(tr.col("Ct_n").num[12], 1.0);
  EXPECT_NEAR(tr.col("Ct_n").num[6], -l * n0, 1e-9);
}

TEST(Analysis, DirectorFrameCutsFollowARotatedLattice) {
  // Lattice along (2, 1) with rods aligned to it: the x' neighbour sits at
  // sqrt(5), the lab-x neighbour only at 5.
  std::vector<double> x, y;
  rotated_lattice(4, 1.0, x, y);
  const double phi = std::atan2(1.0, 2.0);
  std::vector<double> th(x.size(), phi);
  AnalysisOptions o;
  o.what = {"density_correlation"};
  o.bin_width = 0.1;
  Analyzer an(o, {0.01, true});
  an.add_frame(make_frame(20, 20, 0, 0, x, y, th));
  const AnalysisResults r = an.results();
  const Table& t = r.tables.at("density_correlation_cuts");
  const double s5 = std::sqrt(5.0);
  EXPECT_GT(cut_at(t, "x_prime", s5, "C_n"), 10);
  EXPECT_GT(cut_at(t, "y_prime", s5, "C_n"), 10);
  EXPECT_EQ(cut_at(t, "x", s5, "C_n"), -1.0);
  EXPECT_EQ(cut_at(t, "y", s5, "C_n"), -1.0);
  EXPECT_GT(cut_at(t, "x", 5.0, "C_n"), 10);
  EXPECT_GT(cut_at(t, "y", 5.0, "C_n"), 10);
  EXPECT_NEAR(r.summary["director"]["theta2_rad"].get<double>(), phi, 1e-12);
  EXPECT_NEAR(r.summary["director"]["x_prime_angle_rad"].get<double>(), phi, 0.5 * kPi / 180 + 1e-12);
  // A fixed director overrides the ensemble one.
  o.director = 0.0;
  Analyzer fixed(o, {0.01, true});
  fixed.add_frame(make_frame(20, 20, 0, 0, x, y, th));
  EXPECT_EQ(cut_at(fixed.results().tables.at("density_correlation_cuts"), "x_prime", s5, "C_n"), -1.0);
}

TEST(Analysis, UncorrelatedVelocitiesGiveZeroCorrelationAwayFromZero) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0, 20);
  std::normal_distribution<double> g(0, 1);
  AnalysisOptions o;
  o.what = {"velocity_correlation"};
  Analyzer an(o, {0.01, true});
  for (int f = 0; f < 256; ++f) {
    std::vector<double> x, y, th, v;
    for (int i = 0; i < 200; ++i) {
      x.push_back(u(rng));
      y.push_back(u(rng));
      th.push_back(0);
      v.push_back(g(rng));
      v.push_back(g(rng));
    }
    GsdFrame fr = make_frame(20, 20, 0.01 * f, 0.01 * f, x, y, th);
    fr.extras = {{"velocity", v}};
    an.add_frame(fr);
  }
  const AnalysisResults res = an.results();
  const Table& t = res.tables.at("velocity_correlation");
  int tested = 0, within = 0;
  for (std::size_t k = 0; k < t.rows(); ++k) {
    const double r = t.col("r_over_2Rs").num[k], c = t.col("C_vy").num[k], e = t.col("C_vy_err").num[k];
    if (r == 0) {
      // <v_y^2> = 1 from the self terms, diluted by the n0 w^2 ideal-gas
      // pairs per particle that share the window at r = 0 and average zero.
      EXPECT_NEAR(c, 1.0 / (1.0 + 0.5 * 0.25), 0.03);
      continue;
    }
    if (r < 0.5) continue;  // the window still holds the self term
    ASSERT_TRUE(std::isfinite(e) && e > 0) << r;
    ++tested;
    within += std::abs(c) < 3 * e;
  }
  ASSERT_GT(tested, 100);
  EXPECT_GT(within, 0.95 * tested);
}

TEST(Analysis, CellListMatchesBruteForce) {
  std::mt19937_64 rng(11);
  const double lx = 23, ly = 17;
  std::uniform_real_distribution<double> ux(0, lx), uy(0, ly), ut(-kPi, kPi);
  std::normal_distribution<double> g(0, 1);
  for (double r_max : {0.0, 3.0}) {
    AnalysisOptions o;
    o.r_max = r_max;
    o.grid = 5;
    AnalysisOptions ob = o;
    ob.brute_force_pairs = true;
    Analyzer cell(o, {0.01, true}), brute(ob, {0.01, true});
    for (double gamma : {0.0, 0.31, -0.47, 0.5}) {
      std::vector<double> x, y, th, v, w;
      for (int i = 0; i < 300; ++i) {
        x.push_back(ux(rng));
        y.push_back(uy(rng));
        th.push_back(ut(rng));
        v.push_back(g(rng));
        v.push_back(g(rng));
        w.push_back(g(rng));
      }
      GsdFrame f = make_frame(lx, ly, gamma, 3 + gamma, x, y, th);
      f.extras = {{"velocity", v}, {"angular_velocity", w}};
      cell.add_frame(f);
      brute.add_frame(f);
    }
    const AnalysisResults a = cell.results(), b = brute.results();
    ASSERT_EQ(a.tables.size(), b.tables.size());
    int compared = 0;
    for (const auto& [name, ta] : a.tables) {
      const Table& tb = b.tables.at(name);
      ASSERT_EQ(ta.rows(), tb.rows()) << name;
      for (std::size_t c = 0; c < ta.columns.size(); ++c) {
        if (ta.columns[c].is_text) {
          EXPECT_EQ(ta.columns[c].text, tb.columns[c].text);
          continue;
        }
        for (std::size_t k = 0; k < ta.rows(); ++k) {
          const double p = ta.columns[c].num[k], q = tb.columns[c].num[k];
          if (std::isnan(p) && std::isnan(q)) continue;
          ASSERT_NEAR(p, q, 1e-12 * std::max(1.0, std::abs(q))) << name << " " << ta.columns[c].name << " row " << k;
          ++compared;
        }
      }
    }
    EXPECT_GT(compared, 3000);
    // The pair sums are not empty: the comparison means something.
    const Table& cn = a.tables.at("density_correlation_cuts");
    double pairs = 0;
    for (double p : cn.col("pairs").num) pairs += p;
    EXPECT_GT(pairs, 1000);
  }
}

TEST(Analysis, ExponentialFitAndPeakEnvelope) {
  // Shells at x = 2, 4, ... of height 2 exp(-x/3), with a bump between
  // shells at half the next shell's height and noise-free zeros elsewhere.
  std::vector<double> r, c, e;
  for (int k = 0; k < 400; ++k) {
    const double x = 0.05 * k;
    const int m = static_cast<int>(std::lround(x / 2));
    double v = 0;
    if (std::abs(x - 2 * m) < 1e-9 && m >= 1) v = 2.0 * std::exp(-x / 3.0);
    if (std::abs(x - 2 * m - 1) < 1e-9) v = std::exp(-(x + 1) / 3.0);
    r.push_back(x);
    c.push_back(v);
    e.push_back(1e-4);
  }
  const std::vector<std::size_t> peaks = envelope_peaks(r, c, e, 0.5, 10);
  ASSERT_GE(peaks.size(), 5u);
  for (std::size_t p = 0; p < peaks.size(); ++p) EXPECT_NEAR(r[peaks[p]], 2.0 * (p + 1), 1e-9);
  std::vector<double> pr, pc, pe;
  for (std::size_t p : peaks) {
    pr.push_back(r[p]);
    pc.push_back(c[p]);
    pe.push_back(e[p]);
  }
  const ExpFit fit = fit_exponential(pr, pc, pe);
  ASSERT_TRUE(fit.ok) << fit.note;
  EXPECT_NEAR(fit.xi, 3.0, 1e-9);
  EXPECT_NEAR(fit.amplitude, 2.0, 1e-9);
  EXPECT_FALSE(fit_exponential({1, 2}, {1, 0.5}, {}).ok);
  EXPECT_FALSE(fit_exponential({1, 2, 3}, {1, 2, 4}, {}).ok);  // growing: no decay length
}

TEST(Analysis, StrainWindowsAverageEachWindow) {
  std::vector<double> strain, p;
  for (int k = 0; k < 100; ++k) {
    strain.push_back(0.1 * k);
    p.push_back(k < 50 ? 1.0 : 3.0);
  }
  const Table t = strain_window_table({"strain", "pressure"}, {strain, p}, 5.0, {"pressure", "S2"});
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.col("pressure").num[0], 1.0);
  EXPECT_EQ(t.col("pressure").num[1], 3.0);
  EXPECT_EQ(t.col("samples").num[0], 50.0);
  EXPECT_THROW(t.col("S2"), std::out_of_range);
}

// A run of strain 10 sampled every 0.1 ends with a sample at 10.0: it belongs
// to the window [5, 10], not to a window [10, 15) past the end of the run. A
// run of strain 12 has a last window [10, 12] that it only partly fills.
TEST(Analysis, StrainWindowsEndWithTheRun) {
  std::vector<double> strain, p;
  for (int k = 0; k <= 100; ++k) {
    strain.push_back(0.1 * k);
    p.push_back(1.0);
  }
  Table t = strain_window_table({"strain", "pressure"}, {strain, p}, 5.0, {"pressure"});
  ASSERT_EQ(t.rows(), 2u);
  EXPECT_EQ(t.col("gamma1").num[1], 5.0 * 2);
  EXPECT_EQ(t.col("samples").num[1], 51.0);
  for (int k = 101; k <= 120; ++k) {
    strain.push_back(0.1 * k);
    p.push_back(1.0);
  }
  t = strain_window_table({"strain", "pressure"}, {strain, p}, 5.0, {"pressure"});
  ASSERT_EQ(t.rows(), 3u);
  EXPECT_EQ(t.col("samples").num[1], 50.0);
  EXPECT_EQ(t.col("gamma0").num[2], 10.0);
  EXPECT_NEAR(t.col("gamma1").num[2], 12.0, 1e-12);
}

namespace {

const char* kTinyScene = R"([system]
n = 48
packing_fraction = 0.6
asphericity = 4.0
seed = 5

[physics]
shear_rate = 0.01

[run]
strain = 1.0
discard_strain = 0.2
checkpoint_every_strain = 0.5

[output]
timeseries_every_strain = 0.01
trajectory_every_strain = 0.02
per_particle = ["velocity", "angular_velocity"]
)";

// Width and height from the IHDR chunk of a PNG file, or {0, 0}.
std::pair<unsigned, unsigned> png_size(const fs::path& p) {
  const std::string s = test::slurp(p);
  if (s.size() < 24 || s.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0 || s.compare(12, 4, "IHDR") != 0) return {0, 0};
  auto be32 = [&](std::size_t o) {
    return (unsigned(static_cast<unsigned char>(s[o])) << 24) | (unsigned(static_cast<unsigned char>(s[o + 1])) << 16) |
           (unsigned(static_cast<unsigned char>(s[o + 2])) << 8) | unsigned(static_cast<unsigned char>(s[o + 3]));
  };
  return {be32(16), be32(20)};
}

}  // namespace

TEST(Analysis, EndToEndRunAnalyzePlot) {
  const fs::path d = test::fresh_dir("analysis");
  test::write_file(d / "tiny.toml", kTinyScene);
  const test::Result run = test::run_cli("run tiny.toml -o run -q -t 1", d);
  ASSERT_EQ(run.code, 0) << run.output;
  const test::Result an = test::run_cli("analyze run --what all --strain-window 0.25 -q", d);
  ASSERT_EQ(an.code, 0) << an.output;
  const fs::path out = d / "run" / "analysis";
  for (const char* name :
       {"orientation_frames", "orientation_distribution", "flow_profile", "velocity_correlation",
        "density_correlation_cuts", "density_correlation_map", "density_transverse", "nematic_correlation",
        "angular_velocity_correlation", "correlation_lengths", "correlation_length_peaks", "nematic_field",
        "strain_windows"}) {
    const fs::path p = out / (std::string(name) + ".csv");
    ASSERT_TRUE(fs::exists(p)) << p;
    std::stringstream in(test::slurp(p));
    std::string line;
    std::getline(in, line);
    const auto cols = std::count(line.begin(), line.end(), ',') + 1;
    EXPECT_GE(cols, 2) << name;
    int rows = 0;
    while (std::getline(in, line)) {
      ++rows;
      EXPECT_EQ(std::count(line.begin(), line.end(), ',') + 1, cols) << name << ": " << line;
    }
    EXPECT_GT(rows, 0) << name;
  }
  const auto j = test::read_json(out / "summary.json");
  EXPECT_EQ(j["frames"].get<int>(), 51);
  EXPECT_GT(j["frames_ensemble"].get<int>(), 30);
  EXPECT_TRUE(j["observables"]["orientation"]["S2"]["mean"].is_number());
  EXPECT_TRUE(j["skipped"].empty()) << j["skipped"].dump();
  EXPECT_EQ(j["files"].size(), 13u);

  // Asking by name for what the trajectory lacks names the missing entry.
  const test::Result nov = test::run_cli(
      "run tiny.toml -o novel -q -t 1 --set 'output.per_particle=[\"angular_velocity\"]'", d);
  ASSERT_EQ(nov.code, 0) << nov.output;
  const test::Result bad = test::run_cli("analyze novel --what velocity_correlation", d);
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("\"velocity\""), std::string::npos) << bad.output;
  EXPECT_EQ(test::run_cli("analyze novel --what nonsense", d).code, 2);
  const test::Result skip = test::run_cli("analyze novel -q", d);
  EXPECT_EQ(skip.code, 0) << skip.output;
  EXPECT_TRUE(test::read_json(d / "novel" / "analysis" / "summary.json")["skipped"].contains("flow_profile"));

  // Plots, with the Debian python that has matplotlib.
  if (std::system("/usr/bin/python3 -c 'import matplotlib' > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "/usr/bin/python3 has no matplotlib";
  const std::string cmd = "/usr/bin/python3 " SPHEROSHEAR_SOURCE_DIR "/scripts/plot.py '" + (d / "run").string() +
                          "' > '" + (d / "plot.log").string() + "' 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << test::slurp(d / "plot.log");
  int pngs = 0;
  for (const auto& e : fs::directory_iterator(d / "run" / "plots")) {
    if (e.path().extension() != ".png") continue;
    ++pngs;
    const auto [w, h] = png_size(e.path());
    EXPECT_GE(w, 300u) << e.path();
    EXPECT_GE(h, 200u) << e.path();
    EXPECT_LE(w, 4000u) << e.path();
    EXPECT_GT(fs::file_size(e.path()), 5000u) << e.path();
  }
  EXPECT_GE(pngs, 7);
  fs::remove_all(d);
}

// The online analysis of a run ([sample], fed the state at every sample) and
// `analyze` of its trajectory, frames at the same strains with velocities and
// angular velocities: the same frames through the same single pass, so every
// CSV and every summary value the online analysis writes agree bitwise.
TEST(Analysis, OnlineAndOfflineAnalysisOfTheSameRunAgree) {
  const fs::path d = test::fresh_dir("onoff");
  test::write_file(d / "tiny.toml", std::string(kTinyScene) + "\n[sample]\nobservables = [\"all\"]\nevery_strain = 0.02\n");
  const test::Result run = test::run_cli("run tiny.toml -o run -q -t 1", d);
  ASSERT_EQ(run.code, 0) << run.output;
  const fs::path online = d / "run" / "online", offline = d / "run" / "analysis";
  ASSERT_TRUE(fs::exists(offline / "summary.json"));
  fs::rename(offline, online);
  const test::Result an = test::run_cli("analyze run -q", d);
  ASSERT_EQ(an.code, 0) << an.output;
  std::vector<std::string> csvs;
  for (const auto& e : fs::directory_iterator(online))
    if (e.path().extension() == ".csv") csvs.push_back(e.path().filename().string());
  EXPECT_EQ(csvs.size(), 12u);  // all but strain_windows, which needs timeseries.csv
  for (const std::string& c : csvs) {
    ASSERT_TRUE(fs::exists(offline / c)) << c;
    EXPECT_EQ(test::slurp(online / c), test::slurp(offline / c)) << c;
  }
  const auto on = test::read_json(online / "summary.json"), off = test::read_json(offline / "summary.json");
  for (const auto& [key, value] : on.items()) {
    if (key == "files") continue;  // offline adds strain_windows
    ASSERT_TRUE(off.contains(key)) << key;
    EXPECT_EQ(off[key], value) << key;
  }
  EXPECT_EQ(on["frames"].get<int>(), 51);
  EXPECT_EQ(on["director"]["mode"], "ensemble theta2 of the frames used");
  EXPECT_NEAR(on["director"]["theta2_rad"].get<double>(),
              on["observables"]["orientation"]["theta2_rad"]["mean"].get<double>(), 1e-12);
  fs::remove_all(d);
}

// ------------------------------------------------------------ saved state ---

namespace {

std::vector<GsdFrame> random_frames(int count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const double lx = 21, ly = 16;
  std::uniform_real_distribution<double> ux(0, lx), uy(0, ly), ut(-kPi, kPi), small(-0.3, 0.3);
  std::normal_distribution<double> g(0, 1);
  std::vector<GsdFrame> out;
  for (int k = 0; k < count; ++k) {
    std::vector<double> x, y, th, v, w;
    for (int i = 0; i < 90; ++i) {
      x.push_back(ux(rng));
      y.push_back(uy(rng));
      th.push_back(0.4 + small(rng) + (i % 5 == 0 ? ut(rng) : 0.0));
      v.push_back(g(rng));
      v.push_back(g(rng));
      w.push_back(g(rng));
    }
    GsdFrame f = make_frame(lx, ly, std::fmod(0.013 * k, 1.0) - 0.5, 0.013 * k, x, y, th);
    f.step = static_cast<std::uint64_t>(100 * k);
    f.extras = {{"velocity", v}, {"angular_velocity", w}};
    out.push_back(std::move(f));
  }
  return out;
}

AnalysisOptions state_options() {
  AnalysisOptions o;
  o.from_strain = 0.4;
  o.r_max = 4;
  o.grid = 4;
  o.strain_window = 0.3;
  return o;
}

// Every table's CSV text and the summary, as one string.
std::string everything(const AnalysisResults& r) {
  std::string s = r.summary.dump();
  for (const auto& [name, t] : r.tables) s += "\n#" + name + "\n" + t.to_csv();
  return s;
}

}  // namespace

TEST(AnalysisState, RestoreContinuesBitwise) {
  // 150 frames: more than 64 blocks of one frame, so blocks merge before
  // and after some of the cuts.
  const std::vector<GsdFrame> frames = random_frames(150, 3);
  Analyzer whole(state_options(), {0.01, true});
  for (const GsdFrame& f : frames) whole.add_frame(f);
  const std::string expected = everything(whole.results());
  for (std::size_t cut : {std::size_t{0}, std::size_t{1}, std::size_t{20}, std::size_t{31}, std::size_t{97},
                          std::size_t{150}}) {
    Analyzer first(state_options(), {0.01, true});
    for (std::size_t k = 0; k < cut; ++k) first.add_frame(frames[k]);
    const std::string blob = first.save_state();
    Analyzer second(state_options(), {0.01, true});
    second.restore_state(blob);
    EXPECT_EQ(second.frames(), static_cast<std::int64_t>(cut));
    EXPECT_EQ(second.save_state(), blob) << "cut " << cut;
    for (std::size_t k = cut; k < frames.size(); ++k) second.add_frame(frames[k]);
    EXPECT_EQ(everything(second.results()), expected) << "cut " << cut;
    EXPECT_EQ(second.save_state(), whole.save_state()) << "cut " << cut;
  }
  // Twice in a row (a run resumed twice).
  Analyzer a(state_options(), {0.01, true}), b(state_options(), {0.01, true}), c(state_options(), {0.01, true});
  for (std::size_t k = 0; k < 40; ++k) a.add_frame(frames[k]);
  b.restore_state(a.save_state());
  for (std::size_t k = 40; k < 90; ++k) b.add_frame(frames[k]);
  c.restore_state(b.save_state());
  for (std::size_t k = 90; k < frames.size(); ++k) c.add_frame(frames[k]);
  EXPECT_EQ(everything(c.results()), expected);
}

TEST(AnalysisState, RejectsOtherOptionsAndCorruptBlobs) {
  const std::vector<GsdFrame> frames = random_frames(12, 4);
  Analyzer an(state_options(), {0.01, true});
  for (const GsdFrame& f : frames) an.add_frame(f);
  const std::string blob = an.save_state();
  auto error_of = [](const AnalysisOptions& o, AnalysisSystem s, const std::string& b) {
    Analyzer x(o, s);
    try {
      x.restore_state(b);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  AnalysisOptions other = state_options();
  other.bin_width = 0.1;
  EXPECT_NE(error_of(other, {0.01, true}, blob).find("other options"), std::string::npos);
  EXPECT_NE(error_of(other, {0.01, true}, blob).find("bin_width=0.1"), std::string::npos);
  other = state_options();
  other.what = {"orientation"};
  EXPECT_NE(error_of(other, {0.01, true}, blob).find("other options"), std::string::npos);
  EXPECT_NE(error_of(state_options(), {0.02, true}, blob).find("other options"), std::string::npos);
  EXPECT_NE(error_of(state_options(), {0.01, true}, "").find("not a spheroshear analysis state"), std::string::npos);
  EXPECT_NE(error_of(state_options(), {0.01, true}, "garbage garbage garbage").find("analysis state"),
            std::string::npos);
  std::string flipped = blob;
  flipped[blob.size() / 2] ^= 0x10;
  EXPECT_NE(error_of(state_options(), {0.01, true}, flipped).find("checksum"), std::string::npos);
  EXPECT_NE(error_of(state_options(), {0.01, true}, blob.substr(0, blob.size() - 9)).find("analysis state"),
            std::string::npos);
  // A failed restore leaves the Analyzer as it was.
  Analyzer keep(state_options(), {0.01, true});
  keep.add_frame(frames[0]);
  const std::string before = keep.save_state();
  EXPECT_THROW(keep.restore_state(flipped), InputError);
  EXPECT_EQ(keep.save_state(), before);
  // An empty Analyzer's state restores into an empty one.
  Analyzer empty(state_options(), {0.01, true}), empty2(state_options(), {0.01, true});
  empty2.restore_state(empty.save_state());
  EXPECT_EQ(everything(empty2.results()), everything(empty.results()));
}

// A state blob without its checksum, re-sealed with a valid FNV-1a 64 one
// (little-endian), so that the checks behind the checksum are what is tested.
std::string reseal(const std::string& body) {
  std::uint64_t h = 14695981039346656037ull;
  for (unsigned char c : body) {
    h ^= c;
    h *= 1099511628211ull;
  }
  std::string out = body;
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>(static_cast<unsigned char>(h >> (8 * i))));
  return out;
}

TEST(AnalysisState, ForeignVersionAndInnerDamageAreNamed) {
  const std::vector<GsdFrame> frames = random_frames(5, 6);
  Analyzer an(state_options(), {0.01, true});
  for (const GsdFrame& f : frames) an.add_frame(f);
  const std::string blob = an.save_state();
  ASSERT_EQ(blob.substr(0, 12), std::string("SSANALYS\x02\x00\x00\x00", 12));  // magic, u32 version 2
  const std::string body = blob.substr(0, blob.size() - 8);
  ASSERT_EQ(reseal(body), blob);
  auto error_of = [](const std::string& b) {
    Analyzer x(state_options(), {0.01, true});
    try {
      x.restore_state(b);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string v3 = body;
  v3[8] = 3;
  EXPECT_EQ(error_of(reseal(v3)), "analysis state: format version 3, this build reads 2");
  // The last flow window loses a byte: its vector no longer fits.
  const std::string cut = error_of(reseal(body.substr(0, body.size() - 1)));
  EXPECT_EQ(cut.rfind("analysis state: corrupt or truncated (flow window at byte ", 0), 0u) << cut;
  // One byte too many after the last field.
  EXPECT_EQ(error_of(reseal(body + '\0')).rfind("analysis state: corrupt or truncated (trailing bytes", 0), 0u);
}

TEST(AnalysisState, SampleOptionsFollowTheScene) {
  Scene sc = parse_scene(
      "[run]\nstrain = 5.0\ndiscard_strain = 1.5\n[sample]\nobservables = [\"orientation\", \"nematic_field\"]\n"
      "bin_width = 0.1\nwindow = 0.7\nstrip_width = 2.0\nstrain_window = 1.0\ngrid = 6\n",
      "s.toml");
  AnalysisOptions o = sample_analysis_options(sc);
  EXPECT_EQ(o.what, (std::vector<std::string>{"orientation", "nematic_field"}));
  EXPECT_EQ(o.from_strain, 1.5);
  EXPECT_EQ(o.bin_width, 0.1);
  EXPECT_EQ(o.window, 0.7);
  EXPECT_EQ(o.strip_width, 2.0);
  EXPECT_EQ(o.strain_window, 1.0);
  EXPECT_EQ(o.grid, 6);
  EXPECT_FALSE(o.director.has_value());
  sc = parse_scene("[sample]\nobservables = [\"all\"]\nfrom_strain = 0.5\n", "s.toml");
  o = sample_analysis_options(sc);
  EXPECT_TRUE(o.what.empty());
  EXPECT_EQ(o.from_strain, 0.5);
}
