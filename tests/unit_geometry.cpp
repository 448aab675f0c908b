// Spine-spine distance and closest points against an independent reference
// (ternary search on the convex point-to-segment distance), the parallel
// midpoint rule, crossing spines, alpha = 0 and 0.01, and the Lees-Edwards
// minimum image near the strain wrap.
#include <gtest/gtest.h>

#include <limits>

#include <bit>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>

#include "kernels/box.hpp"
#include "kernels/contact.hpp"
#include "kernels/geometry.hpp"
#include "kernels/integrate.hpp"

using namespace spheroshear;

namespace {

double point_segment(double px, double py, double ux, double uy, double a) {
  double t = px * ux + py * uy;
  t = std::max(-a, std::min(a, t));
  return std::hypot(px - t * ux, py - t * uy);
}

// Distance between spine i (centre d, direction ui, half-length ai) and spine
// j (centre 0): minimise the convex function s -> dist(c_i + s u_i, spine j).
double reference_distance(double dx, double dy, double ui, double ai, double uj, double aj) {
  const double uix = std::cos(ui), uiy = std::sin(ui), ujx = std::cos(uj), ujy = std::sin(uj);
  auto f = [&](double s) { return point_segment(dx + s * uix, dy + s * uiy, ujx, ujy, aj); };
  double lo = -ai, hi = ai;
  for (int it = 0; it < 200; ++it) {
    const double m1 = lo + (hi - lo) / 3, m2 = hi - (hi - lo) / 3;
    if (f(m1) < f(m2)) hi = m2; else lo = m1;
  }
  return std::min({f(0.5 * (lo + hi)), f(-ai), f(ai)});
}

SpineClosest closest(double dx, double dy, double ti, double ai, double tj, double aj) {
  return spine_closest(dx, dy, std::cos(ti), std::sin(ti), ai, std::cos(tj), std::sin(tj), aj);
}

void expect_consistent(const SpineClosest& c, double dx, double dy, double ti, double ai, double tj,
                       double aj) {
  // The closest points lie on the spines and their chord is w.
  EXPECT_LE(std::fabs(c.s), ai * (1 + 1e-15));
  EXPECT_LE(std::fabs(c.t), aj * (1 + 1e-15));
  const double wx = dx + c.s * std::cos(ti) - c.t * std::cos(tj);
  const double wy = dy + c.s * std::sin(ti) - c.t * std::sin(tj);
  EXPECT_NEAR(wx, c.wx, 1e-12);
  EXPECT_NEAR(wy, c.wy, 1e-12);
  EXPECT_NEAR(std::sqrt(c.r2), std::hypot(wx, wy), 1e-12);
}

}  // namespace

TEST(Geometry, RandomPairsMatchReference) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 20000; ++k) {
    const double ai = 2 * std::fabs(u(rng)), aj = 2 * std::fabs(u(rng));
    const double dx = 4 * u(rng), dy = 4 * u(rng);
    const double ti = M_PI * u(rng), tj = M_PI * u(rng);
    const SpineClosest c = closest(dx, dy, ti, ai, tj, aj);
    const double ref = reference_distance(dx, dy, ti, ai, tj, aj);
    ASSERT_NEAR(std::sqrt(c.r2), ref, 1e-9) << "pair " << k;
    expect_consistent(c, dx, dy, ti, ai, tj, aj);
  }
}

TEST(Geometry, ParallelStackUsesMidpointOfOverlap) {
  // i above j by h, both along x, i shifted by x0: overlap [max(-A, -x0 - A), min(A, -x0 + A)]
  // in i's parameter.
  const double a = 2, h = 0.8;
  for (double x0 : {0.0, 0.5, 1.7, -3.1}) {
    const SpineClosest c = closest(x0, h, 0, a, 0, a);
    EXPECT_EQ(c.branch, kBranchParallel);
    const double lo = std::max(-a, -x0 - a), hi = std::min(a, -x0 + a);
    EXPECT_DOUBLE_EQ(c.s, 0.5 * (lo + hi));
    EXPECT_DOUBLE_EQ(c.t, 0.5 * (lo + hi) + x0);
    EXPECT_DOUBLE_EQ(std::sqrt(c.r2), h);
    // Symmetric in (i, j): seen from j, the midpoint is the same physical point.
    const SpineClosest r = closest(-x0, -h, 0, a, 0, a);
    EXPECT_DOUBLE_EQ(r.s, c.t);
    EXPECT_DOUBLE_EQ(r.t, c.s);
  }
}

TEST(Geometry, AntiParallelAndNearlyParallel) {
  const double a = 2, h = 0.7;
  const SpineClosest anti = closest(1.0, h, 0, a, M_PI, a);
  EXPECT_EQ(anti.branch, kBranchParallel);
  EXPECT_NEAR(std::sqrt(anti.r2), h, 1e-15);
  EXPECT_NEAR(anti.s, -0.5, 1e-15);  // overlap [-2, 1] in i's parameter
  for (double eps : {1e-15, 1e-13, 1e-9, 1e-6}) {
    const SpineClosest c = closest(1.0, h, eps, a, 0, a);
    EXPECT_TRUE(std::isfinite(c.s) && std::isfinite(c.t));
    EXPECT_NEAR(std::sqrt(c.r2), reference_distance(1.0, h, eps, a, 0, a), 1e-12);
  }
}

TEST(Geometry, CollinearEndToEndAndDisjoint) {
  // Collinear along x, tips touching: distance 0 at the tips.
  const SpineClosest touch = closest(4.0, 0, 0, 2, 0, 2);
  EXPECT_NEAR(std::sqrt(touch.r2), 0, 1e-15);
  EXPECT_DOUBLE_EQ(touch.s, -2);
  EXPECT_DOUBLE_EQ(touch.t, 2);
  const SpineClosest gap = closest(5.0, 0, 0, 2, 0, 2);
  EXPECT_DOUBLE_EQ(std::sqrt(gap.r2), 1.0);
  // T configuration: tip of i touching the middle of j.
  const SpineClosest tee = closest(0.3, 2.5, M_PI / 2, 2, 0, 2);
  EXPECT_NEAR(std::sqrt(tee.r2), 0.5, 1e-15);
  EXPECT_DOUBLE_EQ(tee.s, -2);
  EXPECT_NEAR(tee.t, 0.3, 1e-15);
}

TEST(Geometry, CrossingSpinesGiveZeroAndDefinedNormal) {
  const SpineClosest c = closest(0.2, 0.1, M_PI / 4, 2, -M_PI / 4, 2);
  EXPECT_EQ(c.branch, kBranchCrossing);
  EXPECT_EQ(c.r2, 0);
  PairContact pc;
  ASSERT_TRUE(rod_contact<HarmonicLaw>(0.2, 0.1, std::cos(M_PI / 4), std::sin(M_PI / 4), 2, 0.5,
                                       std::cos(-M_PI / 4), std::sin(-M_PI / 4), 2, 0.5, pc));
  EXPECT_EQ(pc.branch, kBranchCrossing);
  EXPECT_DOUBLE_EQ(std::hypot(pc.fx, pc.fy), 1.0);  // |F| = 1/d at r = 0, d = 1
  // Perpendicular to spine i, pointing from j's centre towards i's.
  EXPECT_NEAR(pc.fx * std::cos(M_PI / 4) + pc.fy * std::sin(M_PI / 4), 0, 1e-15);
  EXPECT_GT(pc.fx * 0.2 + pc.fy * 0.1, 0);
  // Coincident centres, same spine: still finite.
  ASSERT_TRUE(rod_contact<HarmonicLaw>(0, 0, 1, 0, 2, 0.5, 1, 0, 2, 0.5, pc));
  EXPECT_TRUE(std::isfinite(pc.fx) && std::isfinite(pc.fy) && std::isfinite(pc.tau_i));
  EXPECT_DOUBLE_EQ(std::hypot(pc.fx, pc.fy), 1.0);
}

TEST(Geometry, DisksAndNearlyCircular) {
  // alpha = 0: A = 0 reduces to the centre distance, no division anywhere.
  const SpineClosest c = closest(0.3, 0.4, 1.0, 0, -2.0, 0);
  EXPECT_DOUBLE_EQ(std::sqrt(c.r2), 0.5);
  EXPECT_EQ(c.s, 0);
  EXPECT_EQ(c.t, 0);
  // alpha = 0.01: lever arms of 0.005 resolved to full relative precision.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 2000; ++k) {
    const double dx = u(rng), dy = u(rng), ti = M_PI * u(rng), tj = M_PI * u(rng);
    const SpineClosest cc = closest(dx, dy, ti, 0.005, tj, 0.007);
    ASSERT_NEAR(std::sqrt(cc.r2), reference_distance(dx, dy, ti, 0.005, tj, 0.007), 1e-12);
    expect_consistent(cc, dx, dy, ti, 0.005, tj, 0.007);
  }
}

TEST(LeesEdwards, MinimumImageMatchesImageSearchNearWrap) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  const double lx = 12, ly = 10;
  for (double gamma : {0.0, 0.3, 0.5999, 0.6, -0.5999, 1e-12}) {
    const LeesEdwardsBox box = LeesEdwardsBox::make(lx, ly, gamma);
    for (int k = 0; k < 2000; ++k) {
      const double xi = lx * u(rng), yi = ly * u(rng), xj = lx * u(rng), yj = ly * u(rng);
      double dx = xi - xj, dy = yi - yj;
      box.min_image(dx, dy);
      double best = 1e300;
      for (int ky = -1; ky <= 1; ++ky)
        for (int kx = -2; kx <= 2; ++kx) {
          const double ex = xi - (xj + ky * gamma * ly + kx * lx), ey = yi - (yj + ky * ly);
          best = std::min(best, std::hypot(ex, ey));
        }
      // Unique when within a quarter box of each other; the minimum image then is the nearest.
      if (best < 0.25 * std::min(lx, ly)) {
        ASSERT_NEAR(std::hypot(dx, dy), best, 1e-12);
      }
    }
  }
}

// The compare-based minimum image of wrapped points is min_image bit for bit
// wherever the image is unique (within a quarter box), also for points on the
// edges and an ulp outside them (what the kernels' per-step fold may leave),
// for scalars and in every lane of a pack.
TEST(LeesEdwards, WrappedMinimumImageIsTheFloorOneBitForBit) {
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(0, 1);
  const double lx = 12, ly = 10;
  auto point = [&](double l) {
    switch (rng() % 8) {
      case 0: return 0.0;
      case 1: return std::nextafter(l, 0.0);
      case 2: return std::nextafter(0.0, -1.0);  // an ulp outside
      case 3: return l;                          // on the far edge
      default: return l * u(rng);
    }
  };
  int compared = 0;
  for (double gamma : {0.0, 0.3, 0.6, -0.5999, 1e-12, -0.6 + 1e-15}) {
    const LeesEdwardsBox box = LeesEdwardsBox::make(lx, ly, gamma);
    for (int k = 0; k < 20000; ++k) {
      const double xi = point(lx), yi = point(ly), xj = point(lx), yj = point(ly);
      double dx = xi - xj, dy = yi - yj, wx = dx, wy = dy, nx = dx, ny = dy;
      box.min_image(dx, dy);
      box.min_image_wrapped(wx, wy);
      box.min_image_wrapped<false>(nx, ny);
      if (std::hypot(dx, dy) < 0.25 * std::min(lx, ly)) {
        ASSERT_EQ(std::bit_cast<std::uint64_t>(wx), std::bit_cast<std::uint64_t>(dx)) << xi << " " << xj << " " << gamma;
        ASSERT_EQ(std::bit_cast<std::uint64_t>(wy), std::bit_cast<std::uint64_t>(dy)) << yi << " " << yj;
        ++compared;
      }
      double ux = xi - xj, uy = yi - yj;
      LeesEdwardsBox::make(lx, ly, 0.0).min_image<false>(ux, uy);
      if (std::hypot(ux, uy) < 0.25 * std::min(lx, ly)) {
        ASSERT_EQ(std::bit_cast<std::uint64_t>(nx), std::bit_cast<std::uint64_t>(ux));
        ASSERT_EQ(std::bit_cast<std::uint64_t>(ny), std::bit_cast<std::uint64_t>(uy));
      }
    }
  }
  EXPECT_GT(compared, 5000);
  // Lanes of a pack: the scalar result in each.
  const LeesEdwardsBox box = LeesEdwardsBox::make(lx, ly, 0.45);
  alignas(64) double ax[8], ay[8];
  for (int trial = 0; trial < 200; ++trial) {
    for (int l = 0; l < 8; ++l) {
      ax[l] = point(lx) - point(lx);
      ay[l] = point(ly) - point(ly);
    }
    Vd8 px = Vd8::load(ax), py = Vd8::load(ay);
    box.min_image_wrapped(px, py);
    alignas(64) double rx[8], ry[8];
    px.store(rx);
    py.store(ry);
    for (int l = 0; l < 8; ++l) {
      double sx = ax[l], sy = ay[l];
      box.min_image_wrapped(sx, sy);
      ASSERT_EQ(std::bit_cast<std::uint64_t>(rx[l]), std::bit_cast<std::uint64_t>(sx)) << l;
      ASSERT_EQ(std::bit_cast<std::uint64_t>(ry[l]), std::bit_cast<std::uint64_t>(sy)) << l;
    }
  }
}

TEST(LeesEdwards, WrapMapsImagesIntoTheBox) {
  const LeesEdwardsBox box = LeesEdwardsBox::make(12, 10, 0.4);
  double x = 3.0, y = 10.5;  // above the top: image at y - ly sits at x - offset
  box.wrap(x, y);
  EXPECT_NEAR(y, 0.5, 1e-15);
  EXPECT_NEAR(x, 3.0 - 4.0 + 12.0, 1e-14);
  double x2 = 1.0, y2 = -1e-18;  // rounding at the lower edge stays inside
  box.wrap(x2, y2);
  EXPECT_GE(y2, 0.0);
  EXPECT_LT(y2, 10.0);
  EXPECT_GE(x2, 0.0);
  EXPECT_LT(x2, 12.0);
}

// The edges where a fold by y * (1 / ly) rounds the wrong way: a point just
// inside the far edge (0.9 * (1 / 0.9) rounds to 1 for the value below 0.9),
// a denormal y (its product underflows to -0), tiny negative y and x. Every
// result is inside, and inside points keep their bits.
TEST(LeesEdwards, WrapKeepsInsidePointsAndBringsEdgeCasesInside) {
  const double below = std::nextafter(0.9, 0.0);
  for (const double gamma : {0.0, 0.25}) {
    const LeesEdwardsBox box = LeesEdwardsBox::make(0.9, 0.9, gamma);
    double x = 0.3, y = below;
    box.wrap(x, y);
    EXPECT_EQ(y, below);
    EXPECT_EQ(x, 0.3);
    x = below, y = 0.3;
    box.wrap(x, y);
    EXPECT_EQ(x, below);
    EXPECT_EQ(y, 0.3);
    for (const double y0 : {-1e-300, -std::numeric_limits<double>::denorm_min(), -1e-17, 0.9, 1.8 - 1e-17}) {
      for (const double x0 : {0.3, -1e-17, -std::numeric_limits<double>::denorm_min(), 0.9}) {
        double xi = x0, yi = y0;
        box.wrap(xi, yi);
        SCOPED_TRACE("x0 " + std::to_string(x0) + " y0 " + std::to_string(y0));
        EXPECT_GE(yi, 0.0);
        EXPECT_LT(yi, 0.9);
        EXPECT_GE(xi, 0.0);
        EXPECT_LT(xi, 0.9);
      }
    }
  }
}

// rotate_unit (kernels/integrate.hpp) is straight-line code for the vectorised
// particle loop: the series below 0.1 rad, and above it a range reduction,
// the same series at phi / 32 and five doublings. Both must match the
// rotation by cos/sin and keep |u| = 1.
TEST(RotateUnit, MatchesCosSinForSmallAndLargeAngles) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> ang(-spheroshear::kPi, spheroshear::kPi);
  const double phis[] = {0.0,  1e-9, -3e-4, 0.02, -0.0999999, 0.1,  -0.1, 0.25,
                         -0.7, 1.5,  3.1,   -3.14159, 4.0,   -6.5, 12.0, -101.3, 1e3};
  for (const double phi : phis) {
    for (int k = 0; k < 20; ++k) {
      const double th = ang(rng);
      double ux = std::cos(th), uy = std::sin(th);
      const double ex = std::cos(phi) * ux - std::sin(phi) * uy;
      const double ey = std::sin(phi) * ux + std::cos(phi) * uy;
      spheroshear::rotate_unit(ux, uy, phi);
      // 1e3 rad: the reduction's 2 pi carries ~1e-13 relative error per turn.
      const double tol = std::fabs(phi) < 0.1 ? 4e-16 : 2e-14 * (1 + std::fabs(phi) / 10);
      EXPECT_NEAR(ux, ex, tol) << "phi " << phi;
      EXPECT_NEAR(uy, ey, tol) << "phi " << phi;
      EXPECT_NEAR(ux * ux + uy * uy, 1.0, 1e-15) << "phi " << phi;
    }
  }
}

// The pack versions (kernels/simd.hpp, the CPU's pair packs) of the closest
// points, the rod and disk contacts and the minimum image give each lane the
// scalar's bits, on random pairs mixed with crossing, exactly parallel,
// antiparallel, collinear and coincident ones (lanes of one pack take
// different branches).
TEST(Geometry, PackLanesAreTheScalarBody) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0), ang(-3.2, 3.2);
  const LeesEdwardsBox box = LeesEdwardsBox::make(9.0, 7.0, 0.31);
  for (int trial = 0; trial < 200; ++trial) {
    double dx[8], dy[8], uix[8], uiy[8], ujx[8], ujy[8], ai[8], aj[8];
    for (int l = 0; l < 8; ++l) {
      const double ti = ang(rng), tj = ang(rng);
      uix[l] = std::cos(ti);
      uiy[l] = std::sin(ti);
      ujx[l] = std::cos(tj);
      ujy[l] = std::sin(tj);
      ai[l] = 1.5 + 0.5 * u(rng);
      aj[l] = 1.5 + 0.5 * u(rng);
      dx[l] = 3 * u(rng) + (trial % 3 == 0 ? 8.9 : 0.0);  // some across the boundary
      dy[l] = 3 * u(rng) + (trial % 5 == 0 ? -6.9 : 0.0);
    }
    const int special = trial % 8;
    uix[special] = ujx[special] = 1;  // exactly parallel
    uiy[special] = ujy[special] = 0;
    dy[special] = 0.4;
    dx[(special + 1) % 8] = dy[(special + 1) % 8] = 0;  // coincident centres: crossing
    ujx[(special + 2) % 8] = -uix[(special + 2) % 8];  // antiparallel
    ujy[(special + 2) % 8] = -uiy[(special + 2) % 8];
    Vd8 pdx = Vd8::load(dx), pdy = Vd8::load(dy);
    box.min_image(pdx, pdy);
    const SpineClosestT<Vd8> pc = spine_closest<Vd8>(pdx, pdy, Vd8::load(uix), Vd8::load(uiy), Vd8::load(ai),
                                                     Vd8::load(ujx), Vd8::load(ujy), Vd8::load(aj));
    PairContactT<Vd8> prod, pdisk;
    const ContactRangeT<Vd8> range{Vd8(1.1), Vd8(1 / 1.1)};
    const Md8 ptouch = rod_contact<HarmonicLaw, Vd8>(pdx, pdy, Vd8::load(uix), Vd8::load(uiy), Vd8::load(ai),
                                                     Vd8::load(ujx), Vd8::load(ujy), Vd8::load(aj), range, prod);
    const Md8 pdtouch = disk_contact<HertzLaw, Vd8>(pdx, pdy, range, pdisk);
    for (int l = 0; l < 8; ++l) {
      double sx = dx[l], sy = dy[l];
      box.min_image(sx, sy);
      ASSERT_EQ(pdx[l], sx) << trial << " lane " << l;
      ASSERT_EQ(pdy[l], sy) << trial << " lane " << l;
      const SpineClosest c = spine_closest(sx, sy, uix[l], uiy[l], ai[l], ujx[l], ujy[l], aj[l]);
      EXPECT_EQ(pc.s[l], c.s) << trial << " lane " << l;
      EXPECT_EQ(pc.t[l], c.t) << trial << " lane " << l;
      EXPECT_EQ(pc.wx[l], c.wx) << trial << " lane " << l;
      EXPECT_EQ(pc.wy[l], c.wy) << trial << " lane " << l;
      EXPECT_EQ(pc.r2[l], c.r2) << trial << " lane " << l;
      PairContact rod, disk;
      const ContactRangeT<double> r{1.1, 1 / 1.1};
      const bool rod_touch =
          rod_contact<HarmonicLaw, double>(sx, sy, uix[l], uiy[l], ai[l], ujx[l], ujy[l], aj[l], r, rod);
      EXPECT_EQ(lane(ptouch, l), rod_touch) << trial << " lane " << l;
      if (lane(ptouch, l)) {
        EXPECT_EQ(prod.fx[l], rod.fx) << trial << " lane " << l;
        EXPECT_EQ(prod.fy[l], rod.fy) << trial << " lane " << l;
        EXPECT_EQ(prod.tau_i[l], rod.tau_i) << trial << " lane " << l;
        EXPECT_EQ(prod.tau_j[l], rod.tau_j) << trial << " lane " << l;
        EXPECT_EQ(prod.energy[l], rod.energy) << trial << " lane " << l;
      }
      const bool disk_touch = disk_contact<HertzLaw, double>(sx, sy, r, disk);
      EXPECT_EQ(lane(pdtouch, l), disk_touch) << trial << " lane " << l;
      if (lane(pdtouch, l)) {
        EXPECT_EQ(pdisk.fx[l], disk.fx) << trial << " lane " << l;
        EXPECT_EQ(pdisk.fy[l], disk.fy) << trial << " lane " << l;
      }
    }
  }
}

// The float pack (16 lanes, mixed precision) against the scalar float body,
// lane by lane, on the cases above: the separation and orientations rounded
// from double as the mixed pair kernel rounds them, both laws.
TEST(Geometry, FloatPackLanesAreTheScalarFloatBody) {
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(-1.0, 1.0), ang(-3.2, 3.2);
  for (int trial = 0; trial < 200; ++trial) {
    float dx[16], dy[16], uix[16], uiy[16], ujx[16], ujy[16], ai[16], aj[16];
    for (int l = 0; l < 16; ++l) {
      const double ti = ang(rng), tj = ang(rng);
      uix[l] = static_cast<float>(std::cos(ti));
      uiy[l] = static_cast<float>(std::sin(ti));
      ujx[l] = static_cast<float>(std::cos(tj));
      ujy[l] = static_cast<float>(std::sin(tj));
      ai[l] = static_cast<float>(1.5 + 0.5 * u(rng));
      aj[l] = static_cast<float>(1.5 + 0.5 * u(rng));
      dx[l] = static_cast<float>(3 * u(rng));
      dy[l] = static_cast<float>(3 * u(rng));
    }
    const int special = trial % 16;
    uix[special] = ujx[special] = 1;  // exactly parallel
    uiy[special] = ujy[special] = 0;
    dy[special] = 0.4f;
    dx[(special + 1) % 16] = dy[(special + 1) % 16] = 0;  // coincident centres: crossing
    ujx[(special + 2) % 16] = -uix[(special + 2) % 16];  // antiparallel
    ujy[(special + 2) % 16] = -uiy[(special + 2) % 16];
    ujx[(special + 3) % 16] = uix[(special + 3) % 16] + 1e-7f;  // nearly parallel in float
    ujy[(special + 3) % 16] = uiy[(special + 3) % 16];
    const Vf16 pdx = Vf16::load(dx), pdy = Vf16::load(dy);
    const Vf16 pix = Vf16::load(uix), piy = Vf16::load(uiy), pjx = Vf16::load(ujx), pjy = Vf16::load(ujy);
    const Vf16 pai = Vf16::load(ai), paj = Vf16::load(aj);
    const SpineClosestT<Vf16> pc = spine_closest<Vf16>(pdx, pdy, pix, piy, pai, pjx, pjy, paj);
    const ContactRangeT<Vf16> range{Vf16(1.1f), Vf16(1 / 1.1f)};
    PairContactT<Vf16> harm, hertz, pdisk;
    const Mf16 th = rod_contact<HarmonicLaw, Vf16>(pdx, pdy, pix, piy, pai, pjx, pjy, paj, range, harm);
    const Mf16 tz = rod_contact<HertzLaw, Vf16>(pdx, pdy, pix, piy, pai, pjx, pjy, paj, range, hertz);
    const Mf16 td = disk_contact<HertzLaw, Vf16>(pdx, pdy, range, pdisk);
    int touching = 0;
    for (int l = 0; l < 16; ++l) {
      const std::string at = std::to_string(trial) + " lane " + std::to_string(l);
      const SpineClosestT<float> c = spine_closest<float>(dx[l], dy[l], uix[l], uiy[l], ai[l], ujx[l], ujy[l], aj[l]);
      EXPECT_EQ(pc.s[l], c.s) << at;
      EXPECT_EQ(pc.t[l], c.t) << at;
      EXPECT_EQ(pc.r2[l], c.r2) << at;
      const ContactRangeT<float> r{1.1f, 1 / 1.1f};
      PairContactT<float> sh, sz, sd;
      const bool h = rod_contact<HarmonicLaw, float>(dx[l], dy[l], uix[l], uiy[l], ai[l], ujx[l], ujy[l], aj[l], r, sh);
      const bool z = rod_contact<HertzLaw, float>(dx[l], dy[l], uix[l], uiy[l], ai[l], ujx[l], ujy[l], aj[l], r, sz);
      const bool d = disk_contact<HertzLaw, float>(dx[l], dy[l], r, sd);
      ASSERT_EQ(lane(th, l), h) << at;
      ASSERT_EQ(lane(tz, l), z) << at;
      ASSERT_EQ(lane(td, l), d) << at;
      touching += h;
      if (h) {
        EXPECT_EQ(harm.fx[l], sh.fx) << at;
        EXPECT_EQ(harm.fy[l], sh.fy) << at;
        EXPECT_EQ(harm.tau_i[l], sh.tau_i) << at;
        EXPECT_EQ(harm.tau_j[l], sh.tau_j) << at;
        EXPECT_EQ(harm.r[l], sh.r) << at;
        EXPECT_EQ(hertz.fx[l], sz.fx) << at;
        EXPECT_EQ(hertz.tau_i[l], sz.tau_i) << at;
        EXPECT_EQ(hertz.energy[l], sz.energy) << at;
      }
      if (d) {
        EXPECT_EQ(pdisk.fx[l], sd.fx) << at;
        EXPECT_EQ(pdisk.fy[l], sd.fy) << at;
      }
    }
    EXPECT_GT(touching, 0) << trial;
  }
}
