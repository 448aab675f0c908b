// Ordered starts (host/setup/ordered.cpp, docs/initial.md): particle counts and
// sizes, exact packing fraction, no overlaps (brute force over all pairs),
// the structure of each arrangement (stack rows, size-sorted rows with mixed
// interfaces, the defect, row and column shifts), displacements inside the
// Voronoi cell, reproducibility from the seed, the input errors, the scene
// keys' round trip, and scripts/snapshot.py on a GSD of such a start.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "host/base/errors.hpp"
#include "host/io/gsd.hpp"
#include "host/setup/init.hpp"
#include "host/setup/ordered.hpp"
#include "host/scene/scene.hpp"
#include "host/setup/simulation.hpp"
#include "kernels/box.hpp"
#include "kernels/geometry.hpp"

namespace spheroshear {
namespace {

namespace fs = std::filesystem;

Scene ordered_scene(InitialKind kind, std::int64_t n, double phi, std::uint64_t seed = 3,
                    bool displacement = true) {
  Scene s;
  s.system.n = n;
  s.system.packing_fraction = phi;
  s.system.asphericity = 4.0;
  const bool lattice = kind == InitialKind::Lattice || kind == InitialKind::LatticeDefect ||
                       kind == InitialKind::LatticeRowShifts ||
                       kind == InitialKind::LatticeColumnShifts;
  s.system.dispersity = lattice ? Dispersity::Monodisperse : Dispersity::Bidisperse;
  s.system.seed = seed;
  s.initial.kind = kind;
  s.initial.displacement = displacement;
  validate(s);
  return s;
}

struct Built {
  SystemLayout layout;
  OrderedInfo info;
};

Built build(const Scene& s) {
  Built b{make_layout(s), {}};
  b.info = place_ordered(b.layout, s);
  return b;
}

// Every pair, minimum image: spine-spine distance >= R_i + R_j.
void expect_no_overlaps(const Built& b) {
  const ParticleState& s = b.layout.state;
  const LeesEdwardsBox box = LeesEdwardsBox::make(b.layout.lx, b.layout.ly, 0.0);
  int bad = 0;
  for (int i = 0; i < s.size(); ++i)
    for (int j = i + 1; j < s.size(); ++j) {
      double dx = s.x[i] - s.x[j], dy = s.y[i] - s.y[j];
      box.min_image<false>(dx, dy);
      const SpineClosest c = spine_closest(dx, dy, s.ux[i], s.uy[i], s.half_length[i], s.ux[j],
                                           s.uy[j], s.half_length[j]);
      bad += std::sqrt(c.r2) < s.radius[i] + s.radius[j];
    }
  EXPECT_EQ(bad, 0) << "overlapping pairs";
}

void expect_exact_packing(const Built& b, double phi) {
  const ParticleState& s = b.layout.state;
  double area = 0;
  for (int i = 0; i < s.size(); ++i) {
    const double r = s.radius[i], a = s.half_length[i];
    area += 4 * a * r + std::numbers::pi * r * r;
  }
  EXPECT_NEAR(area / (b.layout.lx * b.layout.ly), phi, 1e-12 * phi);
}

void expect_in_box(const Built& b) {
  const ParticleState& s = b.layout.state;
  for (int i = 0; i < s.size(); ++i) {
    ASSERT_GE(s.x[i], 0.0);
    ASSERT_LT(s.x[i], b.layout.lx);
    ASSERT_GE(s.y[i], 0.0);
    ASSERT_LT(s.y[i], b.layout.ly);
  }
}

// Sizes and the index convention: small even, big odd, equal numbers.
void expect_bidisperse_sizes(const ParticleState& s) {
  int big = 0;
  for (int i = 0; i < s.size(); ++i) {
    const bool is_big = i % 2 == 1;
    big += is_big;
    EXPECT_EQ(s.type_id[i], is_big ? 1 : 0);
    EXPECT_DOUBLE_EQ(s.radius[i], is_big ? 0.7 : 0.5);
    EXPECT_DOUBLE_EQ(s.half_length[i], 4 * s.radius[i]);
  }
  EXPECT_EQ(2 * big, s.size());
}

void expect_aligned(const ParticleState& s) {
  for (int i = 0; i < s.size(); ++i) ASSERT_EQ(s.theta[i], 0.0) << i;
}

// Particles grouped by equal y (undisplaced starts): y -> indices.
std::map<long long, std::vector<int>> rows_by_y(const ParticleState& s) {
  std::map<long long, std::vector<int>> rows;
  for (int i = 0; i < s.size(); ++i) rows[std::llround(s.y[i] * 1e6)].push_back(i);
  return rows;
}

double periodic_diff(double a, double b, double period) {
  double d = a - b;
  return d - period * std::floor(d / period + 0.5);
}

// ---------------------------------------------------------- placement grid ---

// PlacementGrid visits every stored centre within `reach` of the query point
// (minimum image), for boxes of one, two, three and many cells a side, with
// points on the cell edges, just below them and just below lx, ly. Each
// stored index is visited at most once.
TEST(PlacementGrid, VisitsEveryCentreWithinReach) {
  struct Case {
    double lx, ly, reach;
  };
  for (const Case c : {Case{10.0, 10.0, 1.0}, Case{0.9, 3.7, 0.3}, Case{5.0, 2.0, 1.9},
                       Case{4.0, 9.0, 2.0}, Case{7.3, 7.3, 10.0}, Case{100.0, 30.0, 1e-9}}) {
    SCOPED_TRACE("box " + std::to_string(c.lx) + " x " + std::to_string(c.ly) + ", reach " +
                 std::to_string(c.reach));
    std::vector<double> xs, ys;
    auto coords = [](double l, double reach) {
      std::vector<double> v = {0.0, std::nextafter(l, 0.0), l / 2};
      for (int k = 1; k * reach < l && k < 40; ++k) {
        v.push_back(k * reach);
        v.push_back(std::nextafter(k * reach, 0.0));
        v.push_back(k * (l / std::floor(l / reach)));
      }
      return v;
    };
    const std::vector<double> cx = coords(c.lx, c.reach), cy = coords(c.ly, c.reach);
    std::mt19937_64 rng(5);
    for (std::size_t k = 0; k < 300; ++k) {
      xs.push_back(k < cx.size() ? cx[k] : uniform01(rng) * c.lx);
      ys.push_back(k < cy.size() ? cy[k] : uniform01(rng) * c.ly);
      if (xs.back() >= c.lx) xs.back() = 0;
      if (ys.back() >= c.ly) ys.back() = 0;
    }
    PlacementGrid grid(c.lx, c.ly, c.reach);
    for (std::size_t j = 0; j < xs.size(); ++j) grid.insert(static_cast<int>(j), xs[j], ys[j]);
    const LeesEdwardsBox box = LeesEdwardsBox::make(c.lx, c.ly, 0.0);
    int missed = 0, twice = 0;
    for (std::size_t i = 0; i < xs.size(); ++i) {
      std::vector<int> seen(xs.size(), 0);
      grid.visit(xs[i], ys[i], [&](int j) {
        ++seen[static_cast<std::size_t>(j)];
        return true;
      });
      for (std::size_t j = 0; j < xs.size(); ++j) {
        double dx = xs[i] - xs[j], dy = ys[i] - ys[j];
        box.min_image<false>(dx, dy);
        if (dx * dx + dy * dy < c.reach * c.reach && seen[j] == 0) ++missed;
        if (seen[j] > 1) ++twice;
      }
    }
    EXPECT_EQ(missed, 0);
    EXPECT_EQ(twice, 0);
  }
}

// ------------------------------------------------------------- bidisperse ---

TEST(OrderedStacks, PaperConfiguration) {
  for (const bool displaced : {false, true}) {
    const Scene sc = ordered_scene(InitialKind::BidisperseStacks, 1120, 0.75, 3, displaced);
    const Built b = build(sc);
    const ParticleState& s = b.layout.state;
    ASSERT_EQ(s.size(), 1120);
    expect_bidisperse_sizes(s);
    expect_aligned(s);
    expect_exact_packing(b, 0.75);
    expect_no_overlaps(b);
    expect_in_box(b);
    EXPECT_EQ(b.info.rows, 16);
    EXPECT_EQ(b.info.columns, 12);
    // 12 stacks of width 2(A+R): 7 x 7 + 5 x 5 = 74; 16 rows of height 7.
    EXPECT_NEAR(b.info.width0, 74.0, 1e-12);
    EXPECT_NEAR(b.info.height0, 112.0, 1e-12);
    EXPECT_NEAR(b.layout.lx / b.layout.ly, 74.0 / 112.0, 1e-12);
    EXPECT_EQ(b.info.kept_at_site, 0);
    if (displaced) continue;
    // Each row of stacks (height 7 s) holds 35 big and 35 small rods, and the
    // rods of a stack share their x.
    const double row_h = 7 * b.info.scale;
    std::vector<int> big(16), small(16);
    std::map<long long, std::set<int>> types_at_x;
    for (int i = 0; i < s.size(); ++i) {
      const int r = static_cast<int>(s.y[i] / row_h);
      ASSERT_LT(r, 16);
      (s.type_id[i] ? big : small)[r]++;
      types_at_x[std::llround(s.x[i] * 1e6) * 100 + r].insert(s.type_id[i]);
    }
    for (int r = 0; r < 16; ++r) {
      EXPECT_EQ(big[r], 35) << "row " << r;
      EXPECT_EQ(small[r], 35) << "row " << r;
    }
    EXPECT_EQ(types_at_x.size(), 16u * 12u);  // 12 stacks per row
    for (const auto& [key, t] : types_at_x) EXPECT_EQ(t.size(), 1u);
  }
}

TEST(OrderedStacks, DisplacementStaysInTheVoronoiCell) {
  const Scene on = ordered_scene(InitialKind::BidisperseStacks, 1120, 0.8, 5, true);
  const Scene off = ordered_scene(InitialKind::BidisperseStacks, 1120, 0.8, 5, false);
  const Built d = build(on), site = build(off);
  ASSERT_EQ(d.layout.lx, site.layout.lx);
  const ParticleState &s = d.layout.state, &c = site.layout.state;
  const LeesEdwardsBox box = LeesEdwardsBox::make(d.layout.lx, d.layout.ly, 0.0);
  double moved = 0;
  int outside = 0;
  for (int i = 0; i < s.size(); ++i) {
    auto dist2 = [&](int j) {
      double dx = s.x[i] - c.x[j], dy = s.y[i] - c.y[j];
      box.min_image<false>(dx, dy);
      return dx * dx + dy * dy;
    };
    const double own = dist2(i);
    moved += std::sqrt(own);
    for (int j = 0; j < s.size(); ++j) outside += j != i && dist2(j) < own;
  }
  EXPECT_EQ(outside, 0) << "particles nearer another lattice site than their own";
  EXPECT_GT(moved / s.size(), 0.05);  // the displacement is real
  expect_no_overlaps(d);
}

TEST(OrderedStacks, ReproducibleFromTheSeed) {
  const Built a = build(ordered_scene(InitialKind::BidisperseStacks, 1120, 0.85, 9));
  const Built b = build(ordered_scene(InitialKind::BidisperseStacks, 1120, 0.85, 9));
  const Built c = build(ordered_scene(InitialKind::BidisperseStacks, 1120, 0.85, 10));
  EXPECT_EQ(a.layout.state.x, b.layout.state.x);
  EXPECT_EQ(a.layout.state.y, b.layout.state.y);
  EXPECT_EQ(a.layout.state.theta, b.layout.state.theta);
  EXPECT_NE(a.layout.state.x, c.layout.state.x);
  // The arrangement itself is random too: different stack orders.
  const Built a0 = build(ordered_scene(InitialKind::BidisperseStacks, 1120, 0.85, 9, false));
  const Built c0 = build(ordered_scene(InitialKind::BidisperseStacks, 1120, 0.85, 10, false));
  EXPECT_NE(a0.layout.state.x, c0.layout.state.x);
}

TEST(OrderedStacks, DenseButReachable) {
  const Scene sc = ordered_scene(InitialKind::BidisperseStacks, 140, 0.95, 2);
  const Built b = build(sc);
  expect_no_overlaps(b);
  expect_exact_packing(b, 0.95);
  // Close packed: total area / (74 x 14).
  const double area = 70 * (4 * 2 * 0.5 + std::numbers::pi * 0.25) * (1 + 1.96);
  EXPECT_NEAR(b.info.max_packing, area / (74.0 * 14.0), 1e-9);
}

TEST(OrderedPhaseSeparated, BigBelowSmallAboveMixedInterfaces) {
  const Scene sc = ordered_scene(InitialKind::PhaseSeparated, 1120, 0.8, 4, false);
  const Built b = build(sc);
  const ParticleState& s = b.layout.state;
  ASSERT_EQ(s.size(), 1120);
  expect_bidisperse_sizes(s);
  expect_aligned(s);
  expect_exact_packing(b, 0.8);
  expect_no_overlaps(b);
  // j = 1120 / 140 = 8: 51 big rows (1.4 high), a mixed row (7), 33 small
  // rows (1) and a mixed row (7), 70 wide.
  const double k = b.info.scale;
  EXPECT_NEAR(b.info.width0, 70.0, 1e-12);
  EXPECT_NEAR(b.info.height0, 51 * 1.4 + 7 + 33 + 7, 1e-9);
  const double m1 = 51 * 1.4 * k, s1 = m1 + 7 * k, m2 = s1 + 33 * k;
  int big_block = 0, small_block = 0, mixed_big[2] = {0, 0}, mixed_small[2] = {0, 0};
  for (int i = 0; i < s.size(); ++i) {
    const bool big = s.type_id[i] == 1;
    if (s.y[i] < m1) {
      EXPECT_TRUE(big) << "small rod in the big block at y = " << s.y[i];
      big_block += big;
    } else if (s.y[i] < s1) {
      (big ? mixed_big : mixed_small)[0]++;
    } else if (s.y[i] < m2) {
      EXPECT_FALSE(big) << "big rod in the small block at y = " << s.y[i];
      small_block += !big;
    } else {
      (big ? mixed_big : mixed_small)[1]++;
    }
  }
  EXPECT_EQ(big_block, 510);
  EXPECT_EQ(small_block, 33 * 14);
  for (int r = 0; r < 2; ++r) {
    EXPECT_EQ(mixed_big[r], 25) << "mixed row " << r;    // 5 big stacks
    EXPECT_EQ(mixed_small[r], 49) << "mixed row " << r;  // 7 small stacks
  }
  // Every row below and above the interfaces is of a single size.
  for (const auto& [y, idx] : rows_by_y(s)) {
    const double yy = s.y[idx[0]];
    if ((yy > m1 && yy < s1) || yy > m2) continue;
    for (int i : idx) EXPECT_EQ(s.type_id[i], s.type_id[idx[0]]);
  }
}

TEST(OrderedPhaseSeparated, DisplacedHasNoOverlaps) {
  const Built b = build(ordered_scene(InitialKind::PhaseSeparated, 560, 0.9, 4));
  expect_no_overlaps(b);
  expect_exact_packing(b, 0.9);
  expect_bidisperse_sizes(b.layout.state);
}

TEST(OrderedSingleSizeRows, RowsOfOneSizeInRandomOrder) {
  const Scene sc = ordered_scene(InitialKind::SingleSizeRows, 1120, 0.85, 6, false);
  const Built b = build(sc);
  const ParticleState& s = b.layout.state;
  expect_bidisperse_sizes(s);
  expect_aligned(s);
  expect_exact_packing(b, 0.85);
  expect_no_overlaps(b);
  const auto rows = rows_by_y(s);
  ASSERT_EQ(rows.size(), 96u);  // 56 rows of 10 big, 40 of 14 small
  int big_rows = 0, changes = 0, last = -1;
  for (const auto& [y, idx] : rows) {
    const int t = s.type_id[idx[0]];
    for (int i : idx) ASSERT_EQ(s.type_id[i], t);
    EXPECT_EQ(idx.size(), t ? 10u : 14u);
    big_rows += t;
    changes += last >= 0 && t != last;
    last = t;
  }
  EXPECT_EQ(big_rows, 56);
  EXPECT_GT(changes, 10);  // shuffled, not sorted
}

// --------------------------------------------------------------- lattices ---

TEST(OrderedLattice, RectangularLattice) {
  Scene sc = ordered_scene(InitialKind::Lattice, 980, 0.8, 1, false);
  const Built b = build(sc);
  const ParticleState& s = b.layout.state;
  ASSERT_EQ(s.size(), 980);
  // n = 980 with a square box: 14 columns of length 5, 70 rows of height 1.
  EXPECT_EQ(b.info.columns, 14);
  EXPECT_EQ(b.info.rows, 70);
  EXPECT_NEAR(b.layout.lx, b.layout.ly, 1e-9);
  expect_aligned(s);
  expect_exact_packing(b, 0.8);
  expect_no_overlaps(b);
  const double k = b.info.scale;
  for (int i = 0; i < s.size(); ++i) {
    EXPECT_DOUBLE_EQ(s.radius[i], 0.5);
    EXPECT_NEAR(periodic_diff(s.x[i], 2.5 * k, 5 * k), 0.0, 1e-9);
    EXPECT_NEAR(periodic_diff(s.y[i], 0.5 * k, k), 0.0, 1e-9);
  }
  // The densest lattice: area / (5 x 1) per rod.
  EXPECT_NEAR(b.info.max_packing, (4 * 2 * 0.5 + std::numbers::pi * 0.25) / 5, 1e-9);
}

TEST(OrderedLattice, DisplacementWithinTheCellRectangle) {
  Scene on = ordered_scene(InitialKind::Lattice, 980, 0.75, 8, true);
  on.initial.columns = 28;  // 28 x 35: another shape, N derived and checked
  Scene off = on;
  off.initial.displacement = false;
  const Built d = build(on), c = build(off);
  EXPECT_EQ(d.info.columns, 28);
  EXPECT_EQ(d.info.rows, 35);
  const double k = d.info.scale;
  double moved = 0;
  for (int i = 0; i < d.layout.state.size(); ++i) {
    const double dx = periodic_diff(d.layout.state.x[i], c.layout.state.x[i], d.layout.lx);
    const double dy = periodic_diff(d.layout.state.y[i], c.layout.state.y[i], d.layout.ly);
    EXPECT_LE(std::fabs(dx), 2.5 * k + 1e-12);
    EXPECT_LE(std::fabs(dy), 0.5 * k + 1e-12);
    moved += std::hypot(dx, dy);
  }
  EXPECT_GT(moved, 0.0);
  expect_no_overlaps(d);
  expect_exact_packing(d, 0.75);
}

TEST(OrderedLattice, DefectOfFiveTurnedRods) {
  for (const bool displaced : {false, true}) {
    const Built b = build(ordered_scene(InitialKind::LatticeDefect, 980, 0.8, 2, displaced));
    const ParticleState& s = b.layout.state;
    expect_no_overlaps(b);
    expect_exact_packing(b, 0.8);
    std::vector<int> turned;
    for (int i = 0; i < s.size(); ++i) {
      if (s.theta[i] == 0.0) continue;
      EXPECT_NEAR(s.theta[i], std::numbers::pi / 2, 1e-15);
      turned.push_back(i);
    }
    ASSERT_EQ(turned.size(), 5u);
    if (displaced) continue;
    // Side by side one rod thickness apart (expanded), at one height, in the
    // block of column 1, rows 1..5: next to the lower left corner.
    const double k = b.info.scale;
    std::vector<double> xs;
    for (int i : turned) {
      xs.push_back(s.x[i]);
      EXPECT_NEAR(s.y[i], 3.5 * k, 1e-9);
    }
    std::sort(xs.begin(), xs.end());
    for (int m = 0; m < 5; ++m) EXPECT_NEAR(xs[m], (5.5 + m) * k, 1e-9);
  }
}

TEST(OrderedLattice, DefectThatDoesNotFitLowersTheMaximum) {
  // alpha = 2: the block of five rods is 3 long, cut into slices 0.6 wide
  // for five upright rods 1 thick, so the start must be expanded by 1/0.6.
  Scene sc = ordered_scene(InitialKind::LatticeDefect, 600, 0.3, 2);
  sc.system.asphericity = 2.0;
  sc.initial.columns = 20;
  Built b{make_layout(sc), {}};
  b.info = place_ordered(b.layout, sc);
  const double lattice_max = (4 * 1.0 * 0.5 + std::numbers::pi * 0.25) / 3;
  EXPECT_NEAR(b.info.max_packing, lattice_max * 0.36, 1e-9);
  expect_no_overlaps(b);
  sc.system.packing_fraction = 0.5 * (b.info.max_packing + lattice_max);
  Built c{make_layout(sc), {}};
  EXPECT_THROW(place_ordered(c.layout, sc), InputError);
}

TEST(OrderedLattice, RowShifts) {
  const Built b = build(ordered_scene(InitialKind::LatticeRowShifts, 980, 0.8, 3, false));
  const ParticleState& s = b.layout.state;
  expect_no_overlaps(b);
  expect_exact_packing(b, 0.8);
  const double cell = 5 * b.info.scale;
  std::vector<double> offsets;
  for (const auto& [y, idx] : rows_by_y(s)) {
    ASSERT_EQ(idx.size(), 14u);
    const double o = std::fmod(s.x[idx[0]], cell);
    for (int i : idx) EXPECT_NEAR(periodic_diff(std::fmod(s.x[i], cell), o, cell), 0.0, 1e-9);
    offsets.push_back(o);
  }
  ASSERT_EQ(offsets.size(), 70u);
  std::sort(offsets.begin(), offsets.end());
  EXPECT_GT(offsets.back() - offsets.front(), 0.5 * cell);  // really shifted
}

TEST(OrderedLattice, ColumnShifts) {
  const Built b = build(ordered_scene(InitialKind::LatticeColumnShifts, 980, 0.8, 3, false));
  const ParticleState& s = b.layout.state;
  expect_no_overlaps(b);
  expect_exact_packing(b, 0.8);
  const double cell = b.info.scale;
  std::map<long long, std::vector<int>> columns;
  for (int i = 0; i < s.size(); ++i) columns[std::llround(s.x[i] * 1e6)].push_back(i);
  ASSERT_EQ(columns.size(), 14u);
  std::vector<double> offsets;
  for (const auto& [x, idx] : columns) {
    ASSERT_EQ(idx.size(), 70u);
    const double o = std::fmod(s.y[idx[0]], cell);
    for (int i : idx) EXPECT_NEAR(periodic_diff(std::fmod(s.y[i], cell), o, cell), 0.0, 1e-9);
    offsets.push_back(o);
  }
  std::sort(offsets.begin(), offsets.end());
  EXPECT_GT(offsets.back() - offsets.front(), 0.5 * cell);
}

TEST(OrderedLattice, ReproducibleFromTheSeed) {
  for (InitialKind kind : {InitialKind::Lattice, InitialKind::LatticeDefect,
                           InitialKind::LatticeRowShifts, InitialKind::LatticeColumnShifts,
                           InitialKind::PhaseSeparated, InitialKind::SingleSizeRows}) {
    const bool mono = kind != InitialKind::PhaseSeparated && kind != InitialKind::SingleSizeRows;
    const std::int64_t n = mono ? 980 : 560;
    const Built a = build(ordered_scene(kind, n, 0.85, 21));
    const Built b = build(ordered_scene(kind, n, 0.85, 21));
    const Built c = build(ordered_scene(kind, n, 0.85, 22));
    EXPECT_EQ(a.layout.state.x, b.layout.state.x) << to_string(kind);
    EXPECT_EQ(a.layout.state.y, b.layout.state.y) << to_string(kind);
    EXPECT_NE(a.layout.state.x, c.layout.state.x) << to_string(kind);
    expect_no_overlaps(a);
  }
}

// ----------------------------------------------------------- setup, errors ---

TEST(OrderedSetup, SetupSimulationUsesTheOrderedStart) {
  const Scene sc = ordered_scene(InitialKind::BidisperseStacks, 1120, 0.8);
  const SimulationSetup setup = setup_simulation(sc, 1);
  const Built b = build(sc);
  EXPECT_EQ(setup.params.lx, b.layout.lx);
  EXPECT_EQ(setup.params.ly, b.layout.ly);
  EXPECT_EQ(setup.state.x, b.layout.state.x);
}

std::string error_of(const std::string& toml, const std::vector<std::string>& sets = {}) {
  try {
    const Scene sc = parse_scene(toml, "scene.toml", sets);
    setup_simulation(sc, 1);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

#define EXPECT_CONTAINS(text, part) \
  EXPECT_NE(std::string(text).find(part), std::string::npos) << (text)

TEST(OrderedErrors, NameTheKey) {
  const std::string stacks =
      "[system]\nn = 1120\npacking_fraction = 0.8\n[initial]\nkind = \"bidisperse_stacks\"\n";
  EXPECT_EQ(error_of(stacks), "(no error)");
  EXPECT_CONTAINS(error_of(stacks, {"initial.rows=16", "system.n=1024"}),
                  "system.n: the bidisperse_stacks start with initial.rows = 16 holds 1120 "
                  "particles; set system.n = 1120");
  EXPECT_CONTAINS(error_of(stacks, {"system.n=1024"}), "system.n: ");
  EXPECT_CONTAINS(error_of(stacks, {"system.n=1024"}), "multiple of 70");
  EXPECT_CONTAINS(error_of(stacks, {"system.packing_fraction=0.96"}),
                  "system.packing_fraction = 0.96: the bidisperse_stacks arrangement");
  EXPECT_CONTAINS(error_of(stacks, {"system.packing_fraction=0.96"}), "reaches at most 0.957");
  EXPECT_CONTAINS(error_of(stacks, {"system.size_ratio=1.3"}), "system.size_ratio: must be 1.4");
  EXPECT_CONTAINS(error_of(stacks, {"system.dispersity=monodisperse"}),
                  "system.dispersity: must be \"bidisperse\"");
  EXPECT_CONTAINS(error_of(stacks, {"system.asphericity=0"}), "system.asphericity: must be > 0");
  EXPECT_CONTAINS(error_of(stacks, {"system.box=[80, 120]"}), "system.box: cannot be used");
  EXPECT_CONTAINS(error_of(stacks, {"initial.columns=12"}), "initial.columns: is not used");
  EXPECT_CONTAINS(error_of(stacks, {"initial.kind=random", "initial.rows=3"}),
                  "initial.rows: is not used by initial.kind = \"random\"");
  EXPECT_CONTAINS(error_of(stacks, {"initial.kind=phase_separated", "initial.columns=15"}),
                  "initial.columns: must be a multiple of 10");
  EXPECT_CONTAINS(error_of(stacks, {"initial.kind=phase_separated", "system.n=140"}),
                  "at least 280");
  EXPECT_CONTAINS(error_of(stacks, {"initial.displacement=1"}),
                  "initial.displacement: must be true or false");
  const std::string lattice =
      "[system]\nn = 980\npacking_fraction = 0.8\ndispersity = \"monodisperse\"\n"
      "[initial]\nkind = \"lattice\"\n";
  EXPECT_EQ(error_of(lattice), "(no error)");
  EXPECT_CONTAINS(error_of(lattice, {"system.dispersity=bidisperse"}),
                  "system.dispersity: must be \"monodisperse\"");
  EXPECT_CONTAINS(error_of(lattice, {"initial.columns=14", "initial.rows=60"}),
                  "holds 840 particles; set system.n = 840");
  EXPECT_CONTAINS(error_of(lattice, {"initial.columns=15"}), "system.n: ");
  EXPECT_CONTAINS(error_of(lattice, {"system.packing_fraction=0.97"}), "reaches at most 0.957");
}

TEST(OrderedScene, KeysRoundTrip) {
  const Scene a = parse_scene(
      "[system]\nn = 980\npacking_fraction = 0.8\ndispersity = \"monodisperse\"\n"
      "[initial]\nkind = \"lattice_row_shifts\"\nrows = 70\ncolumns = 14\ndisplacement = false\n",
      "a.toml");
  EXPECT_EQ(a.initial.kind, InitialKind::LatticeRowShifts);
  const Scene b = parse_scene(to_toml(a), "b.toml");
  EXPECT_EQ(b.initial.kind, a.initial.kind);
  EXPECT_EQ(b.initial.rows, std::optional<std::int64_t>(70));
  EXPECT_EQ(b.initial.columns, std::optional<std::int64_t>(14));
  EXPECT_FALSE(b.initial.displacement);
  EXPECT_EQ(to_toml(b).substr(to_toml(b).find("[system]")),
            to_toml(a).substr(to_toml(a).find("[system]")));
  // Unset dimensions stay unset (derived from n); displacement defaults on.
  const Scene c =
      parse_scene(to_toml(parse_scene("[initial]\nkind = \"random\"\n", "c.toml")), "d.toml");
  EXPECT_FALSE(c.initial.rows.has_value());
  EXPECT_FALSE(c.initial.columns.has_value());
  EXPECT_TRUE(c.initial.displacement);
  for (InitialKind k :
       {InitialKind::BidisperseStacks, InitialKind::PhaseSeparated, InitialKind::SingleSizeRows,
        InitialKind::Lattice, InitialKind::LatticeDefect, InitialKind::LatticeRowShifts,
        InitialKind::LatticeColumnShifts}) {
    EXPECT_TRUE(is_ordered(k));
    const Scene s = parse_scene(
        std::string("[initial]\nkind = \"") + to_string(k) + "\"\n" + "[system]\ndispersity = \"" +
            (k >= InitialKind::Lattice ? "monodisperse" : "bidisperse") + "\"\n",
        "k.toml");
    EXPECT_EQ(s.initial.kind, k);
  }
  EXPECT_FALSE(is_ordered(InitialKind::Random));
  EXPECT_FALSE(is_ordered(InitialKind::File));
}

// ---------------------------------------------------------------- snapshot ---

TEST(OrderedSnapshot, ScriptDrawsAPng) {
  const char* python = "/usr/bin/python3";
  if (!fs::exists(python)) GTEST_SKIP() << "no /usr/bin/python3";
  const Scene sc = ordered_scene(InitialKind::PhaseSeparated, 280, 0.8, 1);
  const Built b = build(sc);
  const fs::path dir =
      fs::temp_directory_path() / ("spheroshear_unit_initial_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const fs::path gsd = dir / "start.gsd", png = dir / "start.png";
  {
    GsdFrame f;
    const ParticleState& s = b.layout.state;
    f.lx = b.layout.lx;
    f.ly = b.layout.ly;
    f.x = s.x;
    f.y = s.y;
    f.theta = s.theta;
    f.type_id.assign(s.type_id.begin(), s.type_id.end());
    f.types = {"small", "big"};
    f.type_radius = {b.layout.small.radius, b.layout.big.radius};
    f.type_half_length = {b.layout.small.half_length, b.layout.big.half_length};
    GsdWriter w(gsd.string(), true);
    w.write_frame(f);
  }
  const std::string cmd = std::string(python) +
                          " " SPHEROSHEAR_SOURCE_DIR "/scripts/snapshot.py '" + gsd.string() +
                          "' --frame 0 --out '" + png.string() + "' > /dev/null";
  ASSERT_EQ(std::system(cmd.c_str()), 0)
      << cmd << " (are python3-gsd and python3-matplotlib installed?)";
  ASSERT_TRUE(fs::exists(png));
  EXPECT_GT(fs::file_size(png), 1000u);
  std::ifstream in(png, std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  EXPECT_EQ(std::string(sig, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace spheroshear
