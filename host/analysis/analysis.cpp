// Analyzer: accumulation of frames into the seed paper's observables.
//
// Every ensemble quantity is a ratio of sums over frames (pair products over
// pair counts, histogram counts over frames, ...). The sums live in Blocks of
// contiguous frames; results() adds the blocks for the value and hands the
// per-block sums to the jackknife of host/base/stats.hpp for the error, so the
// error of a ratio (and of C_S2's subtraction of S2^2) is propagated without
// storing any frame. At most kMaxBlocks blocks exist: when they are full,
// neighbours merge and the block length doubles, as in online binning.
//
// Pair observables share one pass over the pairs of a frame (cell list with
// the Lees-Edwards row shift, or the O(N^2) reference loop): the C_n map, the
// C_n cuts (bins of the bin width) and the windowed cuts of C_vy, C_S2 and
// C_theta' (square window of width `window`, sampled every bin width) along a
// fan of director_bins directions phi_m = m pi / bins over [0, pi). x is m = 0,
// y is m = bins / 2; x' and y' are chosen at results() as the directions
// nearest the ensemble theta2 (and theta2 + pi/2), which only the sums of all
// frames give: so the online analysis and `analyze` run the same single pass
// and agree bitwise. A pair adds to the directions whose line passes within
// the half window of it (a few per pair beyond r ~ w), found from its polar
// angle and tested exactly. Each unordered pair adds both ordered
// pairs (r and -r) so that sums over i != j come out exactly as in the seed;
// self terms i = j enter the windowed sums at the samples whose window holds
// r = 0, as Delta(0) = 1 in the seed's sum over all (i, j).
//
// The parts: analysis.cpp (options, setup, accumulating a frame),
// pair_search.hpp (the cell list of the pair pass), pair_correlations.cpp
// (the pair pass), analysis_results.cpp (sums to tables and summary),
// analysis_state.cpp (save and restore), analysis_tables.cpp (tables, files
// and fits), analysis_run.cpp (the offline driver); analyzer_impl.hpp holds
// the state they share.
#include <algorithm>
#include <cmath>

#include "host/analysis/analyzer_impl.hpp"
#include "host/base/errors.hpp"
#include "host/scene/scene.hpp"

namespace spheroshear {

using namespace analysis_detail;

namespace {

// Default cap on r_max: 6 lengths of an alpha = 4 rod, the range of the
// seed's C_n and C_S2 figures; keeps the pairs per particle independent of N.
constexpr double kDefaultRMax = 30.0;

// theta folded into (-pi/2, pi/2]: spines are head-tail symmetric.
double fold_angle(double t) {
  t -= kPi * std::round(t / kPi);
  if (t <= -0.5 * kPi) t += kPi;
  if (t > 0.5 * kPi) t -= kPi;
  return t;
}

const std::vector<double>* find_extra(const GsdFrame& f, const std::string& name) {
  for (const auto& [n, v] : f.extras)
    if (n == name) return &v;
  return nullptr;
}

}  // namespace

AnalysisSystem analysis_system(const Scene& scene) {
  AnalysisSystem s;
  s.shear_rate = scene.physics.shear_rate;
  s.rods = scene.system.asphericity > 0;
  return s;
}

AnalysisOptions default_analysis_options(const Scene& scene) {
  AnalysisOptions o;
  o.from_strain = scene.run.discard_strain;
  o.bin_width = scene.system.asphericity < 1 ? 0.1 : 0.2;
  return o;
}

AnalysisOptions sample_analysis_options(const Scene& scene) {
  const SampleSpec& s = scene.sample;
  AnalysisOptions o;
  const bool all = std::find(s.observables.begin(), s.observables.end(), "all") != s.observables.end();
  if (!all) o.what = s.observables;  // empty = all as well
  o.from_strain = s.from_strain.value_or(scene.run.discard_strain);
  o.bin_width = s.bin_width;
  o.window = s.window;
  o.strip_width = s.strip_width;
  o.strain_window = s.strain_window;
  o.grid = static_cast<int>(s.grid);
  return o;
}

Analyzer::Impl::Impl(AnalysisOptions o, AnalysisSystem s) : opt(std::move(o)), sys(s) {
  auto wants = [&](const char* name) {
    return opt.what.empty() || std::find(opt.what.begin(), opt.what.end(), name) != opt.what.end();
  };
  for (const std::string& w_ : opt.what)
    if (std::find(analysis_observables().begin(), analysis_observables().end(), w_) ==
        analysis_observables().end())
      throw InputError("unknown observable \"" + w_ + "\"");
  if (!(opt.bin_width > 0) || !(opt.window > 0) || !(opt.strip_width > 0) || !(opt.strain_window > 0) ||
      opt.grid < 1 || opt.theta_bins < 1 || opt.r_max < 0 || opt.director_bins < 2 || opt.director_bins % 2 != 0)
    throw InputError("analysis options: bin width, window, strip width, strain window, grid and theta bins "
                     "must be positive, r_max >= 0, director bins even and >= 2");
  want_orient = wants("orientation") && sys.rods;
  want_flow = wants("flow_profile");
  want_vy = wants("velocity_correlation");
  want_lengths = wants("correlation_lengths");
  want_dens = wants("density_correlation") || want_lengths;
  want_s2 = (wants("nematic_correlation") || want_lengths) && sys.rods;
  want_th = wants("angular_velocity_correlation") && sys.rods;
  want_field = wants("nematic_field") && sys.rods;
  need_pairs = want_vy || want_dens || want_s2 || want_th;
}

Analyzer::Impl::Block Analyzer::Impl::new_block() const {
  Block b;
  b.v[kFrames].assign(1, 0);
  b.v[kOrient].assign(5, 0);
  b.v[kThetaHist].assign(want_orient ? opt.theta_bins : 0, 0);
  const std::size_t cut = static_cast<std::size_t>(ndir) * (kcut + 1);
  b.v[kDensCut].assign(want_dens ? cut : 0, 0);
  b.v[kTilde].assign(want_dens ? ktilde + 1 : 0, 0);
  b.v[kVySum].assign(want_vy ? cut : 0, 0);
  b.v[kS2Sum].assign(want_s2 ? cut : 0, 0);
  b.v[kThSum].assign(want_th ? cut : 0, 0);
  b.v[kWinCnt].assign(want_vy || want_s2 || want_th ? cut : 0, 0);
  b.v[kFlowSum].assign(want_flow ? strips : 0, 0);
  b.v[kFlowCnt].assign(want_flow ? strips : 0, 0);
  return b;
}

void Analyzer::Impl::setup(std::size_t n_, double lx_, double ly_) {
  n = n_;
  lx = lx_;
  ly = ly_;
  if (n == 0) throw InputError("analysis: frame without particles");
  n0 = static_cast<double>(n) / (lx * ly);
  h = opt.bin_width;
  w = opt.window;
  const double margin = std::max(h, w);
  const double limit = 0.5 * std::min(lx, ly) - margin;
  if (need_pairs && !(limit > h))
    throw InputError("analysis: box " + std::to_string(lx) + " x " + std::to_string(ly) +
                     " too small for bin width and window");
  r_max = opt.r_max > 0 ? opt.r_max : std::min(kDefaultRMax, limit);
  if (r_max > limit) {
    r_max_note = "r_max " + std::to_string(opt.r_max) + " lowered to min(Lx, Ly)/2 - max(bin, window) = " +
                 std::to_string(limit) + " for a unique minimum image";
    r_max = limit;
  }
  reach = r_max + margin;
  kcut = static_cast<int>(std::floor(r_max / h + 1e-9));
  kmap = kcut;
  ktilde = static_cast<int>(std::floor((0.5 * ly - 0.5 * h) / h + 1e-9));
  strips = std::max(1, static_cast<int>(std::lround(ly / opt.strip_width)));
  strip = ly / strips;
  if (want_dens) map.assign(static_cast<std::size_t>(2 * kmap + 1) * (2 * kmap + 1), 0);
  ndir = opt.director_bins;
  dphi = kPi / ndir;
  dir_c.resize(ndir);
  dir_s.resize(ndir);
  for (int m = 0; m < ndir; ++m) {
    dir_c[m] = std::cos(m * dphi);
    dir_s[m] = std::sin(m * dphi);
  }
  dir_c[0] = 1;
  dir_s[0] = 0;
  dir_c[ndir / 2] = 0;
  dir_s[ndir / 2] = 1;
  ready = true;
}

Analyzer::Impl::Block& Analyzer::Impl::current_block() {
  if (blocks.empty() || blocks.back().v[kFrames][0] >= static_cast<double>(block_len)) {
    if (blocks.size() == kMaxBlocks) {
      for (std::size_t b = 0; b < kMaxBlocks / 2; ++b) {
        blocks[b] = blocks[2 * b];
        blocks[b].add(blocks[2 * b + 1]);
      }
      blocks.resize(kMaxBlocks / 2);
      block_len *= 2;
    }
    blocks.push_back(new_block());
  }
  return blocks.back();
}

void Analyzer::Impl::add(const GsdFrame& f) {
  double strain = kNaN;
  for (const auto& [name, v] : f.log_scalars)
    if (name == "strain") strain = v;
  if (!std::isfinite(strain)) throw InputError("analysis: frame lacks the log scalar \"strain\"");
  if (!ready) setup(f.x.size(), f.lx, f.ly);
  if (f.x.size() != n || f.y.size() != n || f.theta.size() != n)
    throw InputError("analysis: frame has " + std::to_string(f.x.size()) + " particles, the first had " +
                     std::to_string(n));
  if (f.lx != lx || f.ly != ly) throw InputError("analysis: box size changed between frames");

  const std::vector<double>* vel = find_extra(f, "velocity");
  const std::vector<double>* omega = find_extra(f, "angular_velocity");
  if ((want_flow || want_vy) && !vel)
    throw InputError("analysis: flow_profile and velocity_correlation need velocities; add \"velocity\" to "
                     "output.per_particle");
  if (want_th && !omega)
    throw InputError("analysis: angular_velocity_correlation needs angular velocities; add "
                     "\"angular_velocity\" to output.per_particle");
  if (vel && vel->size() != 2 * n) throw InputError("analysis: velocity must hold 2 columns per particle");
  if (omega && omega->size() != n) throw InputError("analysis: angular_velocity must hold 1 column");

  double c2 = 0, s2 = 0;
  for (double t : f.theta) {
    c2 += std::cos(2 * t);
    s2 += std::sin(2 * t);
  }
  const double inst_theta2 = 0.5 * std::atan2(s2, c2);
  rows.push_back({frames_total, f.step, strain, std::hypot(c2, s2) / n, inst_theta2});

  if (want_field) {
    const int g = opt.grid;
    std::vector<double> cc(g * g, 0), ss(g * g, 0), cnt(g * g, 0);
    for (std::size_t i = 0; i < n; ++i) {
      const int ci = std::clamp(static_cast<int>(f.x[i] / lx * g), 0, g - 1);
      const int cj = std::clamp(static_cast<int>(f.y[i] / ly * g), 0, g - 1);
      cc[cj * g + ci] += std::cos(2 * f.theta[i]);
      ss[cj * g + ci] += std::sin(2 * f.theta[i]);
      cnt[cj * g + ci] += 1;
    }
    for (int c = 0; c < g * g; ++c) {
      const bool any = cnt[c] > 0;
      field.push_back({static_cast<float>(any ? std::hypot(cc[c], ss[c]) / cnt[c] : kNaN),
                       static_cast<float>(any ? 0.5 * std::atan2(ss[c], cc[c]) : kNaN),
                       static_cast<std::uint16_t>(std::min(cnt[c], 65535.0))});
    }
  }

  // Strip means of v_x for this frame (flow windows and the ensemble).
  std::vector<double> strip_sum, strip_cnt;
  if (want_flow) {
    strip_sum.assign(strips, 0);
    strip_cnt.assign(strips, 0);
    for (std::size_t i = 0; i < n; ++i) {
      const int s = std::clamp(static_cast<int>(f.y[i] / strip), 0, strips - 1);
      strip_sum[s] += (*vel)[2 * i];
      strip_cnt[s] += 1;
    }
    FlowWindow& win = windows[static_cast<std::int64_t>(std::floor(strain / opt.strain_window + 1e-9))];
    if (win.sum.empty()) {
      win.sum.assign(strips, 0);
      win.cnt.assign(strips, 0);
    }
    ++win.frames;
    for (int s = 0; s < strips; ++s)
      if (strip_cnt[s] > 0) {
        win.sum[s] += strip_sum[s] / strip_cnt[s];
        win.cnt[s] += 1;
      }
  }
  ++frames_total;
  if (strain + 1e-9 < opt.from_strain) return;

  // Ensemble part.
  ++frames_ensemble;
  Block& b = current_block();
  b.v[kFrames][0] += 1;
  auto& o = b.v[kOrient];
  o[0] += c2;
  o[1] += s2;
  o[2] += static_cast<double>(n);
  if (omega) {
    for (double v : *omega) o[3] += v;
    o[4] += static_cast<double>(n);
  }
  if (want_orient) {
    const double dtheta = kPi / opt.theta_bins;
    for (double t : f.theta) {
      const double u = fold_angle(t) + 0.5 * kPi;  // (0, pi]
      const int k = std::clamp(static_cast<int>(std::ceil(u / dtheta)) - 1, 0, opt.theta_bins - 1);
      b.v[kThetaHist][k] += 1;
    }
  }
  if (want_flow)
    for (int s = 0; s < strips; ++s)
      if (strip_cnt[s] > 0) {
        b.v[kFlowSum][s] += strip_sum[s] / strip_cnt[s];
        b.v[kFlowCnt][s] += 1;
      }
  if (need_pairs) pairs(f, b, vel, omega);
  if (want_dens) tilde(f, b);
}

Analyzer::Analyzer(AnalysisOptions options, AnalysisSystem system)
    : impl_(std::make_unique<Impl>(std::move(options), system)) {}
Analyzer::~Analyzer() = default;
void Analyzer::add_frame(const GsdFrame& frame) { impl_->add(frame); }
std::int64_t Analyzer::frames() const { return impl_->frames_total; }
AnalysisResults Analyzer::results() const { return impl_->results(); }
std::string Analyzer::save_state() const { return impl_->save(); }
void Analyzer::restore_state(const std::string& blob) { impl_->restore(blob); }
void Analyzer::write(const std::string& dir) const { write_results(results(), dir); }

}  // namespace spheroshear
