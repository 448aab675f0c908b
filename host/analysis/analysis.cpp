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
#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <functional>
#include <limits>
#include <numbers>
#include <numeric>
#include <tuple>

#include "host/analysis/analysis.hpp"
#include "host/base/errors.hpp"
#include "host/scene/scene.hpp"
#include "host/base/stats.hpp"
#include "kernels/box.hpp"

namespace spheroshear {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::size_t kMaxBlocks = 64;
// Default cap on r_max: 6 lengths of an alpha = 4 rod, the range of the
// seed's C_n and C_S2 figures; keeps the pairs per particle independent of N.
constexpr double kDefaultRMax = 30.0;
constexpr int kAxes = 4;
const char* const kAxisNames[kAxes] = {"x", "y", "x_prime", "y_prime"};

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

// Calls f(i, j, dx, dy) once for every pair i < j whose minimum-image
// separation (dx, dy) = r_j - r_i has |dx| <= reach and |dy| <= reach.
// Requires reach <= min(lx, ly) / 2 so that the minimum image is unique.
template <class F>
void for_each_pair(const std::vector<double>& x, const std::vector<double>& y, const LeesEdwardsBox& box,
                   double reach, bool brute, F&& f) {
  const int n = static_cast<int>(x.size());
  auto visit = [&](int i, int j) {
    double dx = x[j] - x[i], dy = y[j] - y[i];
    box.min_image(dx, dy);
    if (std::abs(dx) <= reach && std::abs(dy) <= reach) f(i, j, dx, dy);
  };
  if (brute) {
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) visit(i, j);
    return;
  }
  // Cells of side >= reach / m; the image of row r reached across the y
  // boundary k times sits shifted by k * offset in x, so its column window
  // is shifted back by that much. Small grids may list a cell twice: the
  // candidate cells of each particle are deduplicated.
  constexpr int m = 3;
  const int ncx = std::max(1, static_cast<int>(std::floor(box.lx * m / reach)));
  const int ncy = std::max(1, static_cast<int>(std::floor(box.ly * m / reach)));
  const double cw = box.lx / ncx, ch = box.ly / ncy;
  auto cell_x = [&](double v) { return std::clamp(static_cast<int>(std::floor(v / cw)), 0, ncx - 1); };
  auto cell_y = [&](double v) { return std::clamp(static_cast<int>(std::floor(v / ch)), 0, ncy - 1); };
  std::vector<int> start(static_cast<std::size_t>(ncx) * ncy + 1, 0), order(n);
  std::vector<int> cell_of(n);
  for (int i = 0; i < n; ++i) {
    cell_of[i] = cell_y(y[i]) * ncx + cell_x(x[i]);
    ++start[cell_of[i] + 1];
  }
  for (std::size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int i = 0; i < n; ++i) order[fill[cell_of[i]]++] = i;
  }
  auto floordiv = [](int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); };
  std::vector<int> cells;
  for (int i = 0; i < n; ++i) {
    cells.clear();
    const int cyi = cell_y(y[i]);
    for (int dr = -m; dr <= m; ++dr) {
      const int r = cyi + dr;
      const int k = floordiv(r, ncy);
      const int rr = r - k * ncy;
      const double xc = x[i] - k * box.offset;
      const int c0 = static_cast<int>(std::floor((xc - reach) / cw));
      const int c1 = static_cast<int>(std::floor((xc + reach) / cw));
      if (c1 - c0 + 1 >= ncx) {
        for (int c = 0; c < ncx; ++c) cells.push_back(rr * ncx + c);
      } else {
        for (int c = c0; c <= c1; ++c) cells.push_back(rr * ncx + (c - floordiv(c, ncx) * ncx));
      }
    }
    std::sort(cells.begin(), cells.end());
    cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
    for (int c : cells)
      for (int s = start[c]; s < start[c + 1]; ++s)
        if (order[s] > i) visit(i, order[s]);
  }
}

// Per-block sums. Every field is a flat vector; blocks merge by addition.
enum Field {
  kFrames,     // [0] frames in the block
  kOrient,     // [sum cos 2theta, sum sin 2theta, particles, sum theta', particles with theta']
  kThetaHist,  // P(theta) counts
  kDensCut,    // [direction][k] ordered-pair counts in the C_n cut bins
  kTilde,      // [k] ordered-pair counts with y_j - y_i in the bin at y_k (any x)
  kVySum, kS2Sum, kThSum,  // windowed cuts [direction][k]: sums of the pair products
  kWinCnt,     // [direction][k] ordered pairs in the window (shared by the three sums)
  kFlowSum, kFlowCnt,  // [strip] sum over frames of the strip mean v_x, frames with the strip occupied
  kFields
};

struct Block {
  std::vector<double> v[kFields];
  void add(const Block& o) {
    for (int f = 0; f < kFields; ++f)
      for (std::size_t k = 0; k < v[f].size(); ++k) v[f][k] += o.v[f][k];
  }
};

struct FlowWindow {
  std::int64_t frames = 0;
  std::vector<double> sum, cnt;
};

struct FrameRow {
  std::int64_t index;
  std::uint64_t step;
  double strain, s2, theta2;
};

struct FieldCell {
  float s2, theta2;
  std::uint16_t count;
};

Table::Column num_col(std::string name, std::vector<double> v) {
  Table::Column c;
  c.name = std::move(name);
  c.num = std::move(v);
  return c;
}
Table::Column text_col(std::string name, std::vector<std::string> v) {
  Table::Column c;
  c.name = std::move(name);
  c.text = std::move(v);
  c.is_text = true;
  return c;
}

nlohmann::ordered_json finite_or_null(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}
nlohmann::ordered_json entry(const MeanError& m) {
  nlohmann::ordered_json j;
  j["mean"] = finite_or_null(m.mean);
  j["error"] = finite_or_null(m.error);
  return j;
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

struct Analyzer::Impl {
  AnalysisOptions opt;
  AnalysisSystem sys;
  // What to compute.
  bool want_orient = false, want_flow = false, want_vy = false, want_dens = false, want_s2 = false,
       want_th = false, want_lengths = false, want_field = false;
  bool need_pairs = false;

  bool ready = false;
  std::size_t n = 0;
  double lx = 0, ly = 0, n0 = 0;
  double r_max = 0, reach = 0, h = 0, w = 0;
  int kcut = 0;    // cut samples 0..kcut at r_k = k h
  int kmap = 0;    // C_n map bins -kmap..kmap per direction
  int ktilde = 0;  // tilde C_n samples 0..ktilde
  int strips = 0;
  double strip = 0;
  std::string r_max_note;
  int ndir = 0;                     // directions of the cut fan
  double dphi = 0;                  // pi / ndir
  std::vector<double> dir_c, dir_s;  // cos, sin of phi_m (exact at 0 and pi/2)

  std::vector<Block> blocks;
  std::int64_t block_len = 1;
  std::vector<double> map;  // C_n map counts, not blocked (no errors on the map)
  std::int64_t frames_total = 0, frames_ensemble = 0;
  std::vector<FrameRow> rows;
  std::vector<FieldCell> field;  // grid^2 cells per frame, in frame order
  std::map<std::int64_t, FlowWindow> windows;

  Impl(AnalysisOptions o, AnalysisSystem s) : opt(std::move(o)), sys(s) {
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

  Block new_block() const {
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

  void setup(std::size_t n_, double lx_, double ly_) {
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

  Block& current_block() {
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

  void add(const GsdFrame& f);
  void pairs(const GsdFrame& f, Block& b, const std::vector<double>* vel, const std::vector<double>* omega);
  void tilde(const GsdFrame& f, Block& b);
  AnalysisResults results() const;
  std::string save() const;
  void restore(const std::string& blob);
};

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

void Analyzer::Impl::pairs(const GsdFrame& f, Block& b, const std::vector<double>* vel,
                           const std::vector<double>* omega) {
  const LeesEdwardsBox box = LeesEdwardsBox::make(lx, ly, f.xy);
  std::vector<double> c2(n), s2(n);
  for (std::size_t i = 0; i < n; ++i) {
    c2[i] = std::cos(2 * f.theta[i]);
    s2[i] = std::sin(2 * f.theta[i]);
  }
  const int stride = kcut + 1;
  const bool windowed = want_vy || want_s2 || want_th;
  double* dens = want_dens ? b.v[kDensCut].data() : nullptr;
  double* vys = want_vy ? b.v[kVySum].data() : nullptr;
  double* s2s = want_s2 ? b.v[kS2Sum].data() : nullptr;
  double* ths = want_th ? b.v[kThSum].data() : nullptr;
  double* wc = windowed ? b.v[kWinCnt].data() : nullptr;
  const double inv_h = 1.0 / h, half_w = 0.5 * w, half_h = 0.5 * h;
  // Half width of the widest strip a pair can count in: decides which
  // directions are candidates (each is then tested exactly).
  const double half_any = std::max(windowed ? half_w : 0.0, dens ? half_h : 0.0);
  const int km = kmap, mside = 2 * kmap + 1;

  // Adds one ordered pair at separation (par, perp) to the windowed cuts of
  // direction m: samples k with |par - r_k| < w/2, when |perp| < w/2.
  auto windowed_add = [&](int m, double par, double pvy, double pcos, double pth) {
    const int lo = std::max(0, static_cast<int>(std::floor((par - half_w) * inv_h)) + 1);
    const int hi = std::min(kcut, static_cast<int>(std::ceil((par + half_w) * inv_h)) - 1);
    for (int k = lo; k <= hi; ++k) {
      const int idx = m * stride + k;
      if (vys) vys[idx] += pvy;
      if (s2s) s2s[idx] += pcos;
      if (ths) ths[idx] += pth;
      wc[idx] += 1;
    }
  };

  for_each_pair(f.x, f.y, box, reach, opt.brute_force_pairs, [&](int i, int j, double dx, double dy) {
    if (dens) {
      const double kx = std::floor(dx * inv_h + 0.5), ky = std::floor(dy * inv_h + 0.5);
      if (std::abs(kx) <= km && std::abs(ky) <= km) {
        const int ix = static_cast<int>(kx), iy = static_cast<int>(ky);
        map[static_cast<std::size_t>(iy + km) * mside + (ix + km)] += 1;
        map[static_cast<std::size_t>(-iy + km) * mside + (-ix + km)] += 1;
      }
    }
    // Candidate directions: the line at phi_m passes within half_any of the
    // pair when |sin(phi_pair - phi_m)| r < half_any (phi_m modulo pi).
    const double r = std::hypot(dx, dy);
    int m0 = 0, m1 = ndir - 1;
    if (r > half_any) {
      const double phi = std::atan2(dy, dx), delta = std::asin(half_any / r);
      const int a0 = static_cast<int>(std::floor((phi - delta) / dphi)) - 1;
      const int a1 = static_cast<int>(std::ceil((phi + delta) / dphi)) + 1;
      if (a1 - a0 + 1 < ndir) {
        m0 = a0;
        m1 = a1;
      }
    }
    bool products = false;
    double pvy = 0, pcos = 0, pth = 0;
    for (int mm = m0; mm <= m1; ++mm) {
      const int m = ((mm % ndir) + ndir) % ndir;
      // Axis e = (c, s), perpendicular p = (-s, c).
      const double c = dir_c[m], s = dir_s[m];
      const double par = dx * c + dy * s;
      const double perp = dx * -s + dy * c;
      if (dens && std::abs(perp) < half_h) {
        for (double p : {par, -par}) {
          const double k = std::floor(p * inv_h + 0.5);
          if (k >= 0 && k <= kcut) dens[m * stride + static_cast<int>(k)] += 1;
        }
      }
      if (windowed && std::abs(perp) < half_w) {
        if (!products) {
          products = true;
          if (vel) pvy = (*vel)[2 * i + 1] * (*vel)[2 * j + 1];
          pcos = c2[i] * c2[j] + s2[i] * s2[j];  // cos 2(theta_i - theta_j)
          if (omega) pth = (*omega)[i] * (*omega)[j];
        }
        windowed_add(m, par, pvy, pcos, pth);
        windowed_add(m, -par, pvy, pcos, pth);
      }
    }
  });
  if (windowed) {
    double vv = 0, tt = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (vel) vv += (*vel)[2 * i + 1] * (*vel)[2 * i + 1];
      if (omega) tt += (*omega)[i] * (*omega)[i];
    }
    // Self terms: n ordered pairs (i, i) at r = 0, summed first so that
    // their order does not depend on the pair loop.
    const double nn = static_cast<double>(n);
    const int hi = std::min(kcut, static_cast<int>(std::ceil(half_w * inv_h)) - 1);
    for (int m = 0; m < ndir; ++m)
      for (int k = 0; k <= hi; ++k) {
        const int idx = m * stride + k;
        if (vys) vys[idx] += vv;
        if (s2s) s2s[idx] += nn;
        if (ths) ths[idx] += tt;
        wc[idx] += nn;
      }
  }
}

// Transverse density correlation: ordered pairs i != j with y_j - y_i in
// [y_k - h/2, y_k + h/2) at any x. With the y values sorted, the count of
// particles in a periodic interval is two binary searches, so a frame costs
// O(N K log N) however large L_x is.
void Analyzer::Impl::tilde(const GsdFrame& f, Block& b) {
  double* t = b.v[kTilde].data();
  const double half = 0.5 * h;
  if (opt.brute_force_pairs) {
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < n; ++j) {
        if (i == j) continue;
        double dy = f.y[j] - f.y[i];
        dy -= ly * std::floor(dy / ly + 0.5);
        const double k = std::floor(dy / h + 0.5);
        if (k >= 0 && k <= ktilde) t[static_cast<int>(k)] += 1;
      }
    return;
  }
  std::vector<double> ys = f.y;
  std::sort(ys.begin(), ys.end());
  const double nn = static_cast<double>(n);
  // Number of particle images with y < v on the periodic line (0 at v = 0).
  auto below = [&](double v) {
    const double wraps = std::floor(v / ly);
    const double rest = v - wraps * ly;
    return wraps * nn + static_cast<double>(std::lower_bound(ys.begin(), ys.end(), rest) - ys.begin());
  };
  for (int k = 0; k <= ktilde; ++k) {
    double c = 0;
    for (std::size_t i = 0; i < n; ++i) c += below(f.y[i] + k * h + half) - below(f.y[i] + k * h - half);
    if (k == 0) c -= nn;  // each particle lies in its own bin
    t[k] += c;
  }
}

AnalysisResults Analyzer::Impl::results() const {
  AnalysisResults res;
  nlohmann::ordered_json& sum = res.summary;
  sum["frames"] = frames_total;
  sum["frames_ensemble"] = frames_ensemble;
  sum["from_strain"] = opt.from_strain;
  sum["shear_rate"] = sys.shear_rate;
  if (ready) {
    sum["box"] = {{"Lx", lx}, {"Ly", ly}, {"N", n}, {"n0", n0}};
    sum["r_max"] = r_max;
    if (!r_max_note.empty()) sum["r_max_note"] = r_max_note;
  }
  sum["bin_width"] = opt.bin_width;
  sum["window"] = opt.window;
  nlohmann::ordered_json& obs = sum["observables"];
  nlohmann::ordered_json& skipped = sum["skipped"];
  skipped = nlohmann::ordered_json::object();
  if (!sys.rods)
    for (const char* s : {"orientation", "nematic_correlation", "angular_velocity_correlation", "nematic_field"})
      skipped[s] = "disks (alpha = 0) have no orientation";
  if (!ready) return res;

  // Block sums as series over blocks, and the total.
  const std::size_t nb = blocks.size();
  auto series = [&](Field fd, std::size_t idx) {
    std::vector<double> s(nb);
    for (std::size_t k = 0; k < nb; ++k) s[k] = blocks[k].v[fd][idx];
    return s;
  };
  auto jk = [&](std::vector<std::vector<double>> s, const std::function<double(const std::vector<double>&)>& f) {
    return jackknife(s, f, static_cast<int>(std::max<std::size_t>(nb, 1)));
  };
  const double nn = static_cast<double>(n);
  const double rate = sys.shear_rate;
  if (nb == 0) {
    sum["note"] = "no frame at or after from_strain: no ensemble averages";
  }

  // Orientation.
  if (want_orient) {
    Table per;
    std::vector<double> fi, st, ss, s2v, t2v;
    for (const FrameRow& r : rows) {
      fi.push_back(static_cast<double>(r.index));
      st.push_back(static_cast<double>(r.step));
      ss.push_back(r.strain);
      s2v.push_back(r.s2);
      t2v.push_back(r.theta2);
    }
    per.columns = {num_col("frame", fi), num_col("step", st), num_col("strain", ss), num_col("S2", s2v),
                   num_col("theta2_rad", t2v)};
    res.tables["orientation_frames"] = std::move(per);
    if (nb > 0) {
      const auto c = series(kOrient, 0), s = series(kOrient, 1), p = series(kOrient, 2);
      nlohmann::ordered_json o;
      o["S2"] = entry(jk({c, s, p}, [](const std::vector<double>& m) { return std::hypot(m[0], m[1]) / m[2]; }));
      o["theta2_rad"] =
          entry(jk({c, s, p}, [](const std::vector<double>& m) { return 0.5 * std::atan2(m[1], m[0]); }));
      std::vector<double> inst;
      for (const FrameRow& r : rows)
        if (r.strain + 1e-9 >= opt.from_strain) inst.push_back(r.s2);
      o["S2_instantaneous_mean"] = entry(block_average(inst));
      const auto ts = series(kOrient, 3), tn = series(kOrient, 4);
      if (rate > 0 && std::accumulate(tn.begin(), tn.end(), 0.0) > 0)
        o["omega_over_rate"] =
              entry(jk({ts, tn}, [rate](const std::vector<double>& m) { return m[0] / m[1] / rate; }));
      obs["orientation"] = o;
      Table pt;
      const double dtheta = kPi / opt.theta_bins;
      std::vector<double> th, thd, pv, pe;
      for (int k = 0; k < opt.theta_bins; ++k) {
        const double centre = -0.5 * kPi + (k + 0.5) * dtheta;
        th.push_back(centre);
        thd.push_back(centre * 180 / kPi);
        const MeanError m =
            jk({series(kThetaHist, k), p}, [dtheta](const std::vector<double>& v) { return v[0] / v[1] / dtheta; });
        pv.push_back(m.mean);
        pe.push_back(m.error);
      }
      pt.columns = {num_col("theta_rad", th), num_col("theta_deg", thd), num_col("P_per_rad", pv),
                    num_col("P_per_rad_err", pe)};
      res.tables["orientation_distribution"] = std::move(pt);
    }
  }

  // Flow profile: windows of strain, then the ensemble ("all").
  if (want_flow) {
    Table t;
    std::vector<std::string> label;
    std::vector<double> g0, g1, fr, yc, v, ve, aff;
    const double scale = rate > 0 ? 1.0 / rate : 1.0;
    auto add_rows = [&](const std::string& lab, double a, double bnd, double frames, const std::vector<double>& val,
                        const std::vector<double>& err) {
      for (int s = 0; s < strips; ++s) {
        const double y = (s + 0.5) * strip;
        label.push_back(lab);
        g0.push_back(a);
        g1.push_back(bnd);
        fr.push_back(frames);
        yc.push_back(y);
        v.push_back(val[s] * scale);
        ve.push_back(err[s] * scale);
        aff.push_back(rate > 0 ? y : rate * y);
      }
    };
    for (const auto& [k, win] : windows) {
      std::vector<double> val(strips), err(strips, kNaN);
      for (int s = 0; s < strips; ++s) val[s] = win.cnt[s] > 0 ? win.sum[s] / win.cnt[s] : kNaN;
      add_rows("window", k * opt.strain_window, (k + 1) * opt.strain_window, static_cast<double>(win.frames), val,
               err);
    }
    double max_dev = 0;
    if (nb > 0) {
      std::vector<double> val(strips), err(strips);
      for (int s = 0; s < strips; ++s) {
        const MeanError m = jk({series(kFlowSum, s), series(kFlowCnt, s)},
                               [](const std::vector<double>& x) { return x[0] / x[1]; });
        val[s] = m.mean;
        err[s] = m.error;
        if (rate > 0 && std::isfinite(m.mean)) max_dev = std::max(max_dev, std::abs(m.mean / rate - (s + 0.5) * strip));
      }
      add_rows("all", opt.from_strain, rows.empty() ? kNaN : rows.back().strain, static_cast<double>(frames_ensemble),
               val, err);
    }
    t.columns = {text_col("window", label), num_col("gamma0", g0), num_col("gamma1", g1), num_col("frames", fr),
                 num_col("y_over_2Rs", yc), num_col(rate > 0 ? "vx_over_rate" : "vx", v),
                 num_col(rate > 0 ? "vx_over_rate_err" : "vx_err", ve),
                 num_col(rate > 0 ? "affine_vx_over_rate" : "affine_vx", aff)};
    res.tables["flow_profile"] = std::move(t);
    obs["flow_profile"] = {{"strip_width", strip},
                           {"strips", strips},
                           {"strain_window", opt.strain_window},
                           {"affine_profile", "v_x = shear_rate * y, y in [0, Ly) (host flow frame)"},
                           {"max_abs_deviation_over_rate_all", max_dev}};
  }

  if (nb == 0) return res;

  // The director: the ensemble theta2 from the summed cos 2theta, sin 2theta
  // of all blocks (or the fixed one), rounded to the nearest direction of the
  // fan; y' is the direction pi/2 further on.
  double theta2_ens = 0;
  {
    double cs = 0, ss = 0;
    for (const Block& bl : blocks) {
      cs += bl.v[kOrient][0];
      ss += bl.v[kOrient][1];
    }
    theta2_ens = 0.5 * std::atan2(ss, cs);
  }
  const double director = opt.director ? *opt.director : theta2_ens;
  int dir_x = 0;
  {
    const double u = director - kPi * std::floor(director / kPi);  // [0, pi]
    dir_x = static_cast<int>(std::lround(u / dphi)) % ndir;
    if (dir_x < 0) dir_x += ndir;
  }
  const int axis_dir[kAxes] = {0, ndir / 2, dir_x, (dir_x + ndir / 2) % ndir};

  // Cuts: one table per observable, rows (axis, r); cell(d, k) and
  // pairs_of(d, k) take the direction d of the fan.
  const int stride = kcut + 1;
  auto cut_table = [&](const std::string& value, const std::function<MeanError(int d, int k)>& cell,
                       const std::function<double(int d, int k)>& pairs_of) {
    Table t;
    std::vector<std::string> ax;
    std::vector<double> r, c, e, np;
    for (int a = 0; a < kAxes; ++a)
      for (int k = 0; k <= kcut; ++k) {
        const MeanError m = cell(axis_dir[a], k);
        ax.push_back(kAxisNames[a]);
        r.push_back(k * h);
        c.push_back(m.mean);
        e.push_back(m.error);
        np.push_back(pairs_of(axis_dir[a], k));
      }
    t.columns = {text_col("axis", ax), num_col("r_over_2Rs", r), num_col(value, c), num_col(value + "_err", e),
                 num_col("pairs", np)};
    return t;
  };
  auto total = [&](Field fd, std::size_t idx) {
    double s = 0;
    for (const Block& bl : blocks) s += bl.v[fd][idx];
    return s;
  };
  const auto frames_series = series(kFrames, 0);
  const double frames_used = total(kFrames, 0);

  if (want_dens) {
    const double norm = nn * n0 * h * h;
    res.tables["density_correlation_cuts"] = cut_table(
        "C_n",
        [&](int a, int k) {
          return jk({series(kDensCut, a * stride + k), frames_series},
                    [norm](const std::vector<double>& m) { return m[0] / m[1] / norm - 1; });
        },
        [&](int a, int k) { return total(kDensCut, a * stride + k); });
    Table mt;
    std::vector<double> mx, my, mc;
    const int mside = 2 * kmap + 1;
    for (int iy = -kmap; iy <= kmap; ++iy)
      for (int ix = -kmap; ix <= kmap; ++ix) {
        mx.push_back(ix * h);
        my.push_back(iy * h);
        mc.push_back(map[static_cast<std::size_t>(iy + kmap) * mside + (ix + kmap)] / frames_used / norm - 1);
      }
    mt.columns = {num_col("x_over_2Rs", mx), num_col("y_over_2Rs", my), num_col("C_n", mc)};
    res.tables["density_correlation_map"] = std::move(mt);
    Table tt;
    std::vector<double> ty, tc, te;
    const double lxn0 = lx * n0;
    for (int k = 0; k <= ktilde; ++k) {
      const MeanError m = jk({series(kTilde, k), frames_series}, [&](const std::vector<double>& v) {
        return v[0] / v[1] / (nn * h) - lxn0;
      });
      ty.push_back(k * h);
      tc.push_back(m.mean);
      te.push_back(m.error);
    }
    tt.columns = {num_col("y_over_2Rs", ty), num_col("Ct_n", tc), num_col("Ct_n_err", te)};
    res.tables["density_transverse"] = std::move(tt);
  }
  if (want_vy)
    res.tables["velocity_correlation"] = cut_table(
        "C_vy",
        [&](int a, int k) {
          return jk({series(kVySum, a * stride + k), series(kWinCnt, a * stride + k)},
                    [](const std::vector<double>& m) { return m[0] / m[1]; });
        },
        [&](int a, int k) { return total(kWinCnt, a * stride + k); });
  if (want_s2) {
    const auto c = series(kOrient, 0), s = series(kOrient, 1), p = series(kOrient, 2);
    res.tables["nematic_correlation"] = cut_table(
        "C_S2",
        [&](int a, int k) {
          return jk({series(kS2Sum, a * stride + k), series(kWinCnt, a * stride + k), c, s, p},
                    [](const std::vector<double>& m) {
                      const double cc = m[2] / m[4], ss = m[3] / m[4];
                      return m[0] / m[1] - (cc * cc + ss * ss);
                    });
        },
        [&](int a, int k) { return total(kWinCnt, a * stride + k); });
  }
  if (want_th) {
    const auto ts = series(kOrient, 3), tn = series(kOrient, 4);
    const double r2 = rate > 0 ? rate * rate : 1.0;
    res.tables["angular_velocity_correlation"] = cut_table(
        "C_thetaprime",
        [&](int a, int k) {
          return jk({series(kThSum, a * stride + k), series(kWinCnt, a * stride + k), ts, tn},
                    [r2](const std::vector<double>& m) {
                      const double mean = m[2] / m[3];
                      return (m[0] / m[1] - mean * mean) / r2;
                    });
        },
        [&](int a, int k) { return total(kWinCnt, a * stride + k); });
  }
  if (need_pairs) {
    const double axis_angle = dir_x * dphi > 0.5 * kPi ? dir_x * dphi - kPi : dir_x * dphi;
    sum["director"] = {{"mode", opt.director ? "fixed" : "ensemble theta2 of the frames used"},
                       {"theta2_rad", director},
                       {"x_prime_angle_rad", axis_angle},
                       {"angle_step_rad", dphi},
                       {"directions", ndir}};
  }

  // Correlation lengths of C_n and C_S2: peak envelopes where the cut
  // oscillates, the cut itself where it decays monotonically. The windowed
  // C_S2 samples are fitted one window apart, so that their errors are
  // independent; the C_n bins do not overlap.
  if (want_lengths) {
    Table lt, pk;
    std::vector<std::string> lo, la, lm, ln, po, pa, pm;
    std::vector<double> xi, xe, am, ae, chi, np, nf, nm, rf, rl, pr, pc, pe;
    const int hood = std::max(1, static_cast<int>(std::lround(0.5 / h)));
    for (const auto& [name, value, rmin, spacing] : {std::tuple<std::string, std::string, double, double>{
                                                         "density_correlation_cuts", "C_n", h, h},
                                                     {"nematic_correlation", "C_S2", 0.5 * w, std::max(h, w)}}) {
      auto it = res.tables.find(name);
      if (it == res.tables.end()) continue;
      const Table& t = it->second;
      for (int a = 0; a < kAxes; ++a) {
        std::vector<double> r, c, e;
        for (std::size_t row = 0; row < t.rows(); ++row)
          if (t.col("axis").text[row] == kAxisNames[a]) {
            r.push_back(t.col("r_over_2Rs").num[row]);
            c.push_back(t.col(value).num[row]);
            e.push_back(t.col(value + "_err").num[row]);
          }
        const CorrelationLength len = fit_correlation_length(r, c, e, rmin, hood, spacing);
        const ExpFit& fit = len.fit;
        for (std::size_t p : len.points) {
          po.push_back(value);
          pa.push_back(kAxisNames[a]);
          pm.push_back(len.method);
          pr.push_back(r[p]);
          pc.push_back(c[p]);
          pe.push_back(e[p]);
        }
        lo.push_back(value);
        la.push_back(kAxisNames[a]);
        lm.push_back(len.method);
        xi.push_back(fit.ok ? fit.xi : kNaN);
        xe.push_back(fit.ok ? fit.xi_err : kNaN);
        am.push_back(fit.ok ? fit.amplitude : kNaN);
        ae.push_back(fit.ok ? fit.amplitude_err : kNaN);
        chi.push_back(fit.ok ? fit.chi2_red : kNaN);
        np.push_back(len.method == "peaks" ? static_cast<double>(len.points.size()) : 0.0);
        nf.push_back(static_cast<double>(len.points.size()));
        nm.push_back(len.minima);
        rf.push_back(len.r_first);
        rl.push_back(len.r_last);
        ln.push_back(fit.ok ? "" : fit.note);
        nlohmann::ordered_json j;
        j["method"] = len.method;
        j["xi_over_2Rs"] = finite_or_null(fit.ok ? fit.xi : kNaN);
        j["xi_err"] = finite_or_null(fit.ok ? fit.xi_err : kNaN);
        j["peaks"] = len.method == "peaks" ? len.points.size() : 0;
        j["points"] = len.points.size();
        j["r_first_over_2Rs"] = finite_or_null(len.r_first);
        j["r_last_over_2Rs"] = finite_or_null(len.r_last);
        if (!fit.ok) j["note"] = fit.note;
        obs["correlation_lengths"][value][kAxisNames[a]] = j;
      }
    }
    lt.columns = {text_col("observable", lo),      text_col("axis", la),         text_col("method", lm),
                  num_col("xi_over_2Rs", xi),      num_col("xi_err", xe),        num_col("amplitude", am),
                  num_col("amplitude_err", ae),    num_col("chi2_red", chi),     num_col("peaks", np),
                  num_col("points", nf),           num_col("minima", nm),        num_col("r_first_over_2Rs", rf),
                  num_col("r_last_over_2Rs", rl),  text_col("note", ln)};
    pk.columns = {text_col("observable", po), text_col("axis", pa), text_col("method", pm),
                  num_col("r_over_2Rs", pr),  num_col("C", pc),     num_col("C_err", pe)};
    res.tables["correlation_lengths"] = std::move(lt);
    res.tables["correlation_length_peaks"] = std::move(pk);
    // Only asked for the lengths: the cuts they came from stay in memory only.
    auto wanted = [&](const char* s) {
      return opt.what.empty() || std::find(opt.what.begin(), opt.what.end(), s) != opt.what.end();
    };
    if (!wanted("density_correlation"))
      for (const char* s : {"density_correlation_cuts", "density_correlation_map", "density_transverse"})
        res.tables.erase(s);
    if (!wanted("nematic_correlation")) res.tables.erase("nematic_correlation");
  }

  if (want_field) {
    Table t;
    const int g = opt.grid;
    std::vector<double> fi, fs, ci, cj, cx, cy, cn, s2v, t2v;
    for (std::size_t r = 0; r < rows.size(); ++r)
      for (int c = 0; c < g * g; ++c) {
        const FieldCell& fc = field[r * g * g + c];
        fi.push_back(static_cast<double>(rows[r].index));
        fs.push_back(rows[r].strain);
        ci.push_back(c % g);
        cj.push_back(c / g);
        cx.push_back((c % g + 0.5) * lx / g);
        cy.push_back((c / g + 0.5) * ly / g);
        cn.push_back(fc.count);
        s2v.push_back(fc.s2);
        t2v.push_back(fc.theta2);
      }
    t.columns = {num_col("frame", fi),       num_col("strain", fs),     num_col("i", ci),
                 num_col("j", cj),           num_col("x_over_2Rs", cx), num_col("y_over_2Rs", cy),
                 num_col("particles", cn),   num_col("S2", s2v),        num_col("theta2_rad", t2v)};
    res.tables["nematic_field"] = std::move(t);
  }
  sum["blocks"] = nb;
  sum["frames_per_block"] = block_len;
  return res;
}

// ---------------------------------------------------------- saved state ---
//
// Layout (little-endian as the host writes it; checkpoints do not move
// between byte orders): magic "SSANALYS", format version, the options and
// system echo, then the accumulated state, then an FNV-1a 64 checksum of
// everything before it. Doubles and floats are stored as their bytes, so a
// restored Analyzer holds exactly the sums it had.

namespace {

constexpr char kStateMagic[8] = {'S', 'S', 'A', 'N', 'A', 'L', 'Y', 'S'};
constexpr std::uint32_t kStateVersion = 2;

std::uint64_t fnv1a(const char* p, std::size_t len) {
  std::uint64_t h = 14695981039346656037ull;
  for (std::size_t i = 0; i < len; ++i) {
    h ^= static_cast<unsigned char>(p[i]);
    h *= 1099511628211ull;
  }
  return h;
}

struct StateWriter {
  std::string out;
  template <class T>
  void raw(const T& v) {
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  void u64(std::uint64_t v) { raw(v); }
  void i64(std::int64_t v) { raw(v); }
  void f64(double v) { raw(v); }
  void str(const std::string& s) {
    u64(s.size());
    out += s;
  }
  void vec(const std::vector<double>& v) {
    u64(v.size());
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(double));
  }
};

struct StateReader {
  const std::string& in;
  std::size_t pos = 0, end = 0;
  [[noreturn]] void corrupt(const std::string& what) const {
    throw InputError("analysis state: corrupt or truncated (" + what + " at byte " + std::to_string(pos) + ")");
  }
  template <class T>
  T raw(const char* what) {
    T v;
    if (end - pos < sizeof v) corrupt(what);
    std::memcpy(&v, in.data() + pos, sizeof v);
    pos += sizeof v;
    return v;
  }
  std::uint64_t u64(const char* what) { return raw<std::uint64_t>(what); }
  std::int64_t i64(const char* what) { return raw<std::int64_t>(what); }
  double f64(const char* what) { return raw<double>(what); }
  std::uint64_t count(const char* what, std::size_t elem) {
    const std::uint64_t c = u64(what);
    if (c > (end - pos) / elem) corrupt(what);
    return c;
  }
  std::string str(const char* what) {
    const std::uint64_t c = count(what, 1);
    std::string s = in.substr(pos, c);
    pos += c;
    return s;
  }
  std::vector<double> vec(const char* what, std::size_t expect) {
    const std::uint64_t c = count(what, sizeof(double));
    if (c != expect) corrupt(what);
    std::vector<double> v(c);
    if (c > 0) std::memcpy(v.data(), in.data() + pos, c * sizeof(double));  // memcpy(nullptr, ..., 0) is UB
    pos += c * sizeof(double);
    return v;
  }
};

// The options and system as bytes: the blob must match them exactly.
void write_echo(StateWriter& w, const AnalysisOptions& o, const AnalysisSystem& s) {
  w.u64(o.what.size());
  for (const std::string& x : o.what) w.str(x);
  w.f64(o.from_strain);
  w.f64(o.bin_width);
  w.f64(o.window);
  w.f64(o.r_max);
  w.f64(o.strip_width);
  w.f64(o.strain_window);
  w.i64(o.grid);
  w.i64(o.theta_bins);
  w.i64(o.director_bins);
  w.u64(o.director ? 1 : 0);
  w.f64(o.director ? *o.director : 0.0);
  w.u64(o.brute_force_pairs ? 1 : 0);
  w.f64(s.shear_rate);
  w.u64(s.rods ? 1 : 0);
}

std::string describe_options(const AnalysisOptions& o, const AnalysisSystem& s) {
  std::string what;
  for (const std::string& x : o.what) what += (what.empty() ? "" : ",") + x;
  std::ostringstream d;
  d.precision(17);
  d << "what=[" << (what.empty() ? "all" : what) << "] from_strain=" << o.from_strain
    << " bin_width=" << o.bin_width << " window=" << o.window << " r_max=" << o.r_max
    << " strip_width=" << o.strip_width << " strain_window=" << o.strain_window << " grid=" << o.grid
    << " theta_bins=" << o.theta_bins << " director_bins=" << o.director_bins << " director="
    << (o.director ? std::to_string(*o.director) : std::string("ensemble"))
    << " brute_force_pairs=" << o.brute_force_pairs << " shear_rate=" << s.shear_rate << " rods=" << s.rods;
  return d.str();
}

AnalysisOptions read_echo(StateReader& r, AnalysisSystem& s) {
  AnalysisOptions o;
  const std::uint64_t nw = r.count("observables", 8);
  for (std::uint64_t k = 0; k < nw; ++k) o.what.push_back(r.str("observable name"));
  o.from_strain = r.f64("from_strain");
  o.bin_width = r.f64("bin_width");
  o.window = r.f64("window");
  o.r_max = r.f64("r_max");
  o.strip_width = r.f64("strip_width");
  o.strain_window = r.f64("strain_window");
  o.grid = static_cast<int>(r.i64("grid"));
  o.theta_bins = static_cast<int>(r.i64("theta_bins"));
  o.director_bins = static_cast<int>(r.i64("director_bins"));
  const bool has_dir = r.u64("director") != 0;
  const double dir = r.f64("director");
  if (has_dir) o.director = dir;
  o.brute_force_pairs = r.u64("brute_force_pairs") != 0;
  s.shear_rate = r.f64("shear_rate");
  s.rods = r.u64("rods") != 0;
  return o;
}

}  // namespace

std::string Analyzer::Impl::save() const {
  StateWriter w;
  w.out.append(kStateMagic, sizeof kStateMagic);
  w.raw(kStateVersion);
  write_echo(w, opt, sys);
  w.u64(ready ? 1 : 0);
  if (ready) {
    w.u64(n);
    w.f64(lx);
    w.f64(ly);
  }
  w.i64(frames_total);
  w.i64(frames_ensemble);
  w.i64(block_len);
  w.u64(blocks.size());
  for (const Block& b : blocks)
    for (int fd = 0; fd < kFields; ++fd) w.vec(b.v[fd]);
  w.vec(map);
  w.u64(rows.size());
  for (const FrameRow& r : rows) {
    w.i64(r.index);
    w.u64(r.step);
    w.f64(r.strain);
    w.f64(r.s2);
    w.f64(r.theta2);
  }
  w.u64(field.size());
  for (const FieldCell& c : field) {
    w.raw(c.s2);
    w.raw(c.theta2);
    w.raw(c.count);
  }
  w.u64(windows.size());
  for (const auto& [k, win] : windows) {
    w.i64(k);
    w.i64(win.frames);
    w.vec(win.sum);
    w.vec(win.cnt);
  }
  w.u64(fnv1a(w.out.data(), w.out.size()));
  return std::move(w.out);
}

void Analyzer::Impl::restore(const std::string& blob) {
  if (blob.size() < sizeof kStateMagic + sizeof kStateVersion + sizeof(std::uint64_t) ||
      std::memcmp(blob.data(), kStateMagic, sizeof kStateMagic) != 0)
    throw InputError("analysis state: not a spheroshear analysis state (bad magic or too short)");
  StateReader r{blob, sizeof kStateMagic, blob.size() - sizeof(std::uint64_t)};
  std::uint64_t sum_stored;
  std::memcpy(&sum_stored, blob.data() + r.end, sizeof sum_stored);
  if (fnv1a(blob.data(), r.end) != sum_stored) throw InputError("analysis state: checksum mismatch (corrupt data)");
  const auto version = r.raw<std::uint32_t>("version");
  if (version != kStateVersion)
    throw InputError("analysis state: format version " + std::to_string(version) + ", this build reads " +
                     std::to_string(kStateVersion));
  {
    const std::size_t echo_begin = r.pos;
    AnalysisSystem s_saved;
    const AnalysisOptions o_saved = read_echo(r, s_saved);
    StateWriter mine;
    write_echo(mine, opt, sys);
    if (blob.compare(echo_begin, r.pos - echo_begin, mine.out) != 0)
      throw InputError("analysis state was saved with other options or system: saved " +
                       describe_options(o_saved, s_saved) + "; now " + describe_options(opt, sys));
  }
  // Rebuild into a copy, so that a throw leaves *this unchanged.
  Impl t(opt, sys);
  if (r.u64("ready") != 0) {
    const std::uint64_t nn = r.u64("particles");
    const double lx_ = r.f64("Lx"), ly_ = r.f64("Ly");
    if (nn == 0 || nn > (1ull << 40) || !(lx_ > 0) || !(ly_ > 0) || !std::isfinite(lx_) || !std::isfinite(ly_))
      r.corrupt("box");
    t.setup(static_cast<std::size_t>(nn), lx_, ly_);
  }
  t.frames_total = r.i64("frames");
  t.frames_ensemble = r.i64("ensemble frames");
  t.block_len = r.i64("block length");
  if (t.frames_total < 0 || t.frames_ensemble < 0 || t.frames_ensemble > t.frames_total || t.block_len < 1)
    r.corrupt("counters");
  const std::uint64_t nb = r.u64("blocks");
  if (nb > kMaxBlocks || (nb > 0 && !t.ready)) r.corrupt("blocks");
  const Block shape = t.ready ? t.new_block() : Block{};
  for (std::uint64_t k = 0; k < nb; ++k) {
    Block b;
    for (int fd = 0; fd < kFields; ++fd) b.v[fd] = r.vec("block sums", shape.v[fd].size());
    t.blocks.push_back(std::move(b));
  }
  t.map = r.vec("density map", t.map.size());
  const std::uint64_t nr = r.count("frame rows", 40);
  if (static_cast<std::int64_t>(nr) != t.frames_total) r.corrupt("frame rows");
  for (std::uint64_t k = 0; k < nr; ++k) {
    FrameRow row;
    row.index = r.i64("frame row");
    row.step = r.u64("frame row");
    row.strain = r.f64("frame row");
    row.s2 = r.f64("frame row");
    row.theta2 = r.f64("frame row");
    t.rows.push_back(row);
  }
  const std::uint64_t nf = r.count("field cells", 10);
  const std::uint64_t cells = static_cast<std::uint64_t>(opt.grid) * opt.grid;
  if (nf != (t.want_field ? nr * cells : 0)) r.corrupt("field cells");
  t.field.resize(nf);
  for (FieldCell& c : t.field) {
    c.s2 = r.raw<float>("field cell");
    c.theta2 = r.raw<float>("field cell");
    c.count = r.raw<std::uint16_t>("field cell");
  }
  const std::uint64_t nwin = r.count("flow windows", 40);
  for (std::uint64_t k = 0; k < nwin; ++k) {
    const std::int64_t key = r.i64("flow window");
    FlowWindow win;
    win.frames = r.i64("flow window");
    win.sum = r.vec("flow window", static_cast<std::size_t>(t.strips));
    win.cnt = r.vec("flow window", static_cast<std::size_t>(t.strips));
    t.windows[key] = std::move(win);
  }
  if (r.pos != r.end) r.corrupt("trailing bytes");
  *this = std::move(t);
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
