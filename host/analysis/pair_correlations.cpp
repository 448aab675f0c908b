// The pair pass of a frame: the C_n map, the C_n cuts and the windowed cuts
// of C_vy, C_S2 and C_theta' along the fan of directions (analysis.cpp says
// how), and the transverse density correlation.
#include <algorithm>
#include <cmath>
#include <vector>

#include "host/analysis/analyzer_impl.hpp"
#include "host/analysis/pair_search.hpp"
#include "kernels/box.hpp"

namespace spheroshear {

using namespace analysis_detail;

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
    // Only y is folded: the count is over any x.
    const LeesEdwardsBox fold = LeesEdwardsBox::make(lx, ly, 0);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < n; ++j) {
        if (i == j) continue;
        double dx = 0, dy = f.y[j] - f.y[i];
        fold.min_image<false>(dx, dy);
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

}  // namespace spheroshear
