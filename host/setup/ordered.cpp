// Ordered starts (seed Sec. V): see host/setup/ordered.hpp and docs/initial.md.
//
// Flow of place_ordered():
//   1. build the reference arrangement: rods aligned with x, each centred in
//      its tile (the rod's bounding rectangle 2(A+R) x 2R, or a slice of the
//      defect's block), the tiles filling the reference box W0 x H0 exactly;
//   2. hand the sites to the particle indices (bidisperse: small sites to the
//      even, big sites to the odd indices, the layout's convention);
//   3. find the smallest expansion s_min without overlaps (1 for a true
//      tiling; more for a defect that does not fit its slot) and expand by
//      s = sqrt(phi0 / phi), phi0 = total area / (W0 H0), so that the packing
//      fraction is exactly the scene's;
//   4. displace each rod in turn by rejection: a point uniform in the disk of
//      radius s h_max around its site (the Voronoi cell lies inside it, since
//      every point is within h_max, the largest tile half-diagonal, of the
//      centre of the tile holding it) is kept when no other site is nearer
//      and the rod there overlaps no other rod where that one is now. The rod
//      stays at its site (which no rod overlaps) if no try succeeds.

#include "host/setup/ordered.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/base/errors.hpp"
#include "kernels/box.hpp"
#include "kernels/geometry.hpp"

namespace spheroshear {
namespace {

// 5 big and 7 small rods stack to the same height because 5 R_b = 7 R_s.
constexpr int kBigPerStack = 5, kSmallPerStack = 7;
// The paper's rows: 7 big and 5 small stacks, 35 rods of each size.
constexpr int kBigStacksPerRow = 7, kSmallStacksPerRow = 5;
// Big rods per row of the single-size-row kinds when initial.columns is unset.
constexpr std::int64_t kDefaultRowColumns = 10;
// The defect: this many stacked rods, turned by 90 degrees.
constexpr int kDefectRods = 5;

struct Site {
  double x, y, theta;
  bool big;
  double tile_hw, tile_hh;  // half sides of the tile
};

struct Arrangement {
  std::vector<Site> sites;
  double width = 0, height = 0;
  int rows = 0, columns = 0;
};

// Bounding rectangle of a rod aligned with x.
struct RodBox {
  double length, thickness;
};
RodBox rod_box(const ShapeConstants& c) { return {2 * (c.half_length + c.radius), 2 * c.radius}; }

struct Stack {
  bool big;
  int rods;
};

// Appends stacks side by side from x = 0 with their bottom at y0; returns the
// height of the row (all stacks of a row are equally high by construction).
double add_row(Arrangement& a, double y0, const std::vector<Stack>& stacks, const RodBox& small,
               const RodBox& big) {
  double x0 = 0, height = 0;
  for (const Stack& st : stacks) {
    const RodBox& b = st.big ? big : small;
    for (int k = 0; k < st.rods; ++k)
      a.sites.push_back({x0 + 0.5 * b.length, y0 + (k + 0.5) * b.thickness, 0.0, st.big,
                         0.5 * b.length, 0.5 * b.thickness});
    x0 += b.length;
    height = std::max(height, st.rods * b.thickness);
  }
  a.width = std::max(a.width, x0);
  ++a.rows;
  return height;
}

// Fisher-Yates with this file's own uniform numbers (std::shuffle's sequence
// is not the same across standard libraries).
template <class T>
void shuffle(std::vector<T>& v, std::mt19937_64& rng) {
  for (std::size_t i = v.size(); i > 1; --i) {
    const auto j =
        std::min(static_cast<std::size_t>(uniform01(rng) * static_cast<double>(i)), i - 1);
    std::swap(v[i - 1], v[j]);
  }
}

std::vector<Stack> mixed_row(int big_stacks, int small_stacks, std::mt19937_64& rng) {
  std::vector<Stack> row(static_cast<std::size_t>(big_stacks), Stack{true, kBigPerStack});
  row.insert(row.end(), static_cast<std::size_t>(small_stacks), Stack{false, kSmallPerStack});
  shuffle(row, rng);
  return row;
}

// A row of single rods end to end.
std::vector<Stack> single_row(bool big, std::int64_t rods) {
  return std::vector<Stack>(static_cast<std::size_t>(rods), Stack{big, 1});
}

std::string kind_name(const Scene& sc) { return to_string(sc.initial.kind); }

[[noreturn]] void wrong_n(const Scene& sc, const std::string& given, std::int64_t holds) {
  std::ostringstream m;
  m << "system.n: the " << kind_name(sc) << " start with " << given << " holds " << holds
    << " particles; set system.n = " << holds;
  throw InputError(m.str());
}

// n must be a positive multiple of `unit`, at least `least`: the number of
// repeated units (rows, bands) that n makes, or an InputError with the
// nearest valid values.
std::int64_t units_of_n(const Scene& sc, std::int64_t unit, std::int64_t least,
                        const std::string& what, const std::string& hint = "") {
  const std::int64_t n = sc.system.n;
  if (n % unit == 0 && n >= least) return n / unit;
  const std::int64_t below = n / unit * unit, above = std::max(below + unit, least);
  std::ostringstream m;
  m << "system.n: the " << kind_name(sc) << " start is built of " << what << " holding " << unit
    << " particles each, so n must be a multiple of " << unit;
  if (least > unit) m << " and at least " << least;
  m << " (got " << n << "): set system.n = ";
  if (below >= least) m << below << " or ";
  m << above << hint;
  throw InputError(m.str());
}

// The paper's rows of 7 big and 5 small stacks in random order.
Arrangement bidisperse_stacks(const Scene& sc, const SystemLayout& L, std::mt19937_64& rng) {
  constexpr int per_row = kBigStacksPerRow * kBigPerStack + kSmallStacksPerRow * kSmallPerStack;
  const InitialSpec& ini = sc.initial;
  std::int64_t rows;
  if (ini.rows) {
    rows = *ini.rows;
    if (rows * per_row != sc.system.n)
      wrong_n(sc, "initial.rows = " + std::to_string(rows), rows * per_row);
  } else {
    rows = units_of_n(sc, per_row, per_row, "rows of 7 big and 5 small stacks",
                      ", or set initial.rows (the paper's 16 rows hold 1120)");
  }
  Arrangement a;
  double y = 0;
  for (std::int64_t r = 0; r < rows; ++r)
    y += add_row(a, y, mixed_row(kBigStacksPerRow, kSmallStacksPerRow, rng), rod_box(L.small),
                 rod_box(L.big));
  a.height = y;
  a.columns = kBigStacksPerRow + kSmallStacksPerRow;
  return a;
}

// Rows of single rods, c big ones or 7c/5 small ones (the same length). A band
// of 7 big and 5 small rows holds 7c rods of each size; n fixes the bands.
// phase_separated: 7j - 5 big rows, a mixed row of c/2 big and 7c/10 small
// stacks (2.5c big, 4.9c small rods), 5j - 7 small rows and a second mixed
// row, which again holds 7jc rods of each size. single_size_rows: 7j big and
// 5j small rows in random order.
Arrangement single_size_bands(const Scene& sc, const SystemLayout& L, std::mt19937_64& rng) {
  const bool separated = sc.initial.kind == InitialKind::PhaseSeparated;
  const std::int64_t c = sc.initial.columns.value_or(kDefaultRowColumns);
  const std::int64_t small_per_row = c / 5 * 7;
  const std::string given = "initial.columns = " + std::to_string(c);
  const std::int64_t j =
      units_of_n(sc, 14 * c, (separated ? 2 : 1) * 14 * c,
                 "bands of 7 rows of big and 5 rows of small rods (" + given + ")");
  const RodBox small = rod_box(L.small), big = rod_box(L.big);
  Arrangement a;
  double y = 0;
  if (separated) {
    const auto mixed_big = static_cast<int>(c / 2), mixed_small = static_cast<int>(c / 10 * 7);
    for (std::int64_t r = 0; r < 7 * j - 5; ++r)
      y += add_row(a, y, single_row(true, c), small, big);
    y += add_row(a, y, mixed_row(mixed_big, mixed_small, rng), small, big);
    for (std::int64_t r = 0; r < 5 * j - 7; ++r)
      y += add_row(a, y, single_row(false, small_per_row), small, big);
    y += add_row(a, y, mixed_row(mixed_big, mixed_small, rng), small, big);
  } else {
    std::vector<int> order(static_cast<std::size_t>(7 * j), 1);  // 1 = big row
    order.insert(order.end(), static_cast<std::size_t>(5 * j), 0);
    shuffle(order, rng);
    for (const int b : order)
      y += add_row(a, y, single_row(b != 0, b ? c : small_per_row), small, big);
  }
  a.height = y;
  a.columns = static_cast<int>(c);
  return a;
}

// Lattice columns x rows: from the keys, or the factorisation of n whose
// box is nearest to aspect_ratio_xy.
std::pair<std::int64_t, std::int64_t> lattice_dims(const Scene& sc, const RodBox& rod) {
  const InitialSpec& ini = sc.initial;
  const std::int64_t n = sc.system.n;
  if (ini.columns && ini.rows) {
    if (*ini.columns * *ini.rows != n)
      wrong_n(sc,
              "initial.columns = " + std::to_string(*ini.columns) +
                  " and initial.rows = " + std::to_string(*ini.rows),
              *ini.columns * *ini.rows);
    return {*ini.columns, *ini.rows};
  }
  if (ini.columns || ini.rows) {
    const bool cols = ini.columns.has_value();
    const std::int64_t k = cols ? *ini.columns : *ini.rows;
    if (n % k != 0) {
      std::ostringstream m;
      m << "system.n: the " << kind_name(sc) << " start with initial."
        << (cols ? "columns" : "rows") << " = " << k << " needs n a multiple of " << k << " (got "
        << n << "): set system.n = " << std::max<std::int64_t>(k, n / k * k) << " or "
        << (n / k + 1) * k;
      throw InputError(m.str());
    }
    return cols ? std::pair{k, n / k} : std::pair{n / k, k};
  }
  std::pair<std::int64_t, std::int64_t> best{n, 1};
  double best_err = INFINITY;
  for (std::int64_t c = 1; c <= n; ++c) {
    if (n % c) continue;
    const double err =
        std::fabs(std::log(c * rod.length / ((n / c) * rod.thickness) / sc.system.aspect_ratio_xy));
    if (err < best_err) best_err = err, best = {c, n / c};
  }
  return best;
}

// Rectangular lattice of rods end to end along x, stacked along y, with the
// kind's variation.
Arrangement lattice(const Scene& sc, const SystemLayout& L, std::mt19937_64& rng) {
  const RodBox rod = rod_box(L.small);
  // Plain variables, not a structured binding: the lambda below captures c,
  // which clang < 16 refuses for bindings (C++20 P1091).
  const auto dims = lattice_dims(sc, rod);
  const std::int64_t c = dims.first, r = dims.second;
  const InitialKind kind = sc.initial.kind;
  if (kind == InitialKind::LatticeDefect && (c < 2 || r < kDefectRods + 1)) {
    std::ostringstream m;
    m << "initial.kind: \"lattice_defect\" needs at least 2 columns and " << kDefectRods + 1
      << " rows to hold the defect next to the corner (got " << c << " x " << r << ")";
    throw InputError(m.str());
  }
  Arrangement a;
  a.columns = static_cast<int>(c);
  a.rows = static_cast<int>(r);
  a.width = c * rod.length;
  a.height = r * rod.thickness;
  for (std::int64_t j = 0; j < r; ++j)
    for (std::int64_t i = 0; i < c; ++i)
      a.sites.push_back({(i + 0.5) * rod.length, (j + 0.5) * rod.thickness, 0.0, false,
                         0.5 * rod.length, 0.5 * rod.thickness});
  auto site = [&](std::int64_t i, std::int64_t j) -> Site& {
    return a.sites[static_cast<std::size_t>(j * c + i)];
  };
  // A shift by one lattice period changes nothing, so one period is the range.
  if (kind == InitialKind::LatticeRowShifts) {
    for (std::int64_t j = 0; j < r; ++j) {
      const double shift = uniform01(rng) * rod.length;
      for (std::int64_t i = 0; i < c; ++i) site(i, j).x += shift;
    }
  }
  if (kind == InitialKind::LatticeColumnShifts) {
    for (std::int64_t i = 0; i < c; ++i) {
      const double shift = uniform01(rng) * rod.thickness;
      for (std::int64_t j = 0; j < r; ++j) site(i, j).y += shift;
    }
  }
  if (kind == InitialKind::LatticeDefect) {
    // Column 1, rows 1..5: one tile in from the lower left corner, so that it
    // does not straddle the periodic boundary in pictures. The block of five
    // tiles (2(A+R) x 10R) is cut into five upright slices, one per turned rod;
    // for alpha = 4 each slice is exactly the turned rod's bounding box.
    const double slice = rod.length / kDefectRods, block_h = kDefectRods * rod.thickness;
    for (int k = 0; k < kDefectRods; ++k) {
      Site& s = site(1, 1 + k);
      s.x = rod.length + (k + 0.5) * slice;
      s.y = rod.thickness + 0.5 * block_h;
      s.theta = 0.5 * std::numbers::pi;
      s.tile_hw = 0.5 * slice;
      s.tile_hh = 0.5 * block_h;
    }
  }
  const LeesEdwardsBox cell = LeesEdwardsBox::make(a.width, a.height, 0.0);
  for (Site& s : a.sites) cell.wrap(s.x, s.y);
  return a;
}

Arrangement build(const Scene& sc, const SystemLayout& L, std::mt19937_64& rng) {
  switch (sc.initial.kind) {
    case InitialKind::BidisperseStacks:
      return bidisperse_stacks(sc, L, rng);
    case InitialKind::PhaseSeparated:
    case InitialKind::SingleSizeRows:
      return single_size_bands(sc, L, rng);
    case InitialKind::Lattice:
    case InitialKind::LatticeDefect:
    case InitialKind::LatticeRowShifts:
    case InitialKind::LatticeColumnShifts:
      return lattice(sc, L, rng);
    default:
      throw std::logic_error("place_ordered: not an ordered initial.kind");
  }
}

// Centre distance beyond which two rods cannot touch.
double contact_reach(const ParticleState& s) {
  double a = 0, r = 0;
  for (int i = 0; i < s.size(); ++i)
    a = std::max(a, s.half_length[i]), r = std::max(r, s.radius[i]);
  return 2 * (a + r);
}

// Rod i at (x, y) overlaps rod j: spine-spine distance below R_i + R_j.
bool overlaps(const ParticleState& s, int i, double x, double y, int j, const LeesEdwardsBox& box) {
  double dx = x - s.x[j], dy = y - s.y[j];
  box.min_image<false>(dx, dy);
  const SpineClosest c =
      spine_closest(dx, dy, s.ux[i], s.uy[i], s.half_length[i], s.ux[j], s.uy[j], s.half_length[j]);
  const double d = s.radius[i] + s.radius[j];
  return c.r2 < d * d;
}

bool any_overlap(const ParticleState& s, double lx, double ly) {
  const LeesEdwardsBox box = LeesEdwardsBox::make(lx, ly, 0.0);
  PlacementGrid grid(lx, ly, contact_reach(s));
  for (int i = 0; i < s.size(); ++i) grid.insert(i, s.x[i], s.y[i]);
  for (int i = 0; i < s.size(); ++i) {
    const bool clear = grid.visit(
        s.x[i], s.y[i], [&](int j) { return j <= i || !overlaps(s, i, s.x[i], s.y[i], j, box); });
    if (!clear) return true;
  }
  return false;
}

// Centres of the reference sites expanded by `scale`, wrapped into the box.
void expand(ParticleState& s, const Arrangement& a, const std::vector<int>& site_of, double scale) {
  const LeesEdwardsBox box = LeesEdwardsBox::make(scale * a.width, scale * a.height, 0.0);
  for (int i = 0; i < s.size(); ++i) {
    const Site& site = a.sites[static_cast<std::size_t>(site_of[i])];
    double x = scale * site.x, y = scale * site.y;
    box.wrap(x, y);
    s.x[i] = x;
    s.y[i] = y;
  }
}

// Smallest expansion >= 1 without overlaps, to a relative 1e-15. Overlap-free
// is monotone in the expansion for every pair (the spine distance is convex
// in it and zero at zero), so bisection finds the threshold.
double min_scale(ParticleState s, const Arrangement& a, const std::vector<int>& site_of) {
  auto clear_at = [&](double scale) {
    expand(s, a, site_of, scale);
    return !any_overlap(s, scale * a.width, scale * a.height);
  };
  if (clear_at(1.0)) return 1.0;
  double lo = 1.0, hi = 2.0;
  while (!clear_at(hi)) {
    lo = hi;
    hi *= 2;
    if (hi > 1e6) throw std::logic_error("place_ordered: no overlap-free expansion found");
  }
  while (hi - lo > 1e-15 * hi) {
    const double mid = 0.5 * (lo + hi);
    (clear_at(mid) ? hi : lo) = mid;
  }
  return hi;
}

// Step 4 of the flow above; returns how many rods kept their site.
int displace(ParticleState& s, const std::vector<double>& sx, const std::vector<double>& sy,
             double lx, double ly, double h, std::int64_t max_attempts, std::mt19937_64& rng) {
  const int n = s.size();
  const LeesEdwardsBox box = LeesEdwardsBox::make(lx, ly, 0.0);
  PlacementGrid sites(lx, ly, h), rods(lx, ly, contact_reach(s));
  for (int i = 0; i < n; ++i) {
    sites.insert(i, sx[i], sy[i]);
    rods.insert(i, s.x[i], s.y[i]);
  }
  int kept = 0;
  for (int i = 0; i < n; ++i) {
    bool moved = false;
    for (std::int64_t attempt = 0; attempt < max_attempts && !moved; ++attempt) {
      const double dx = (2 * uniform01(rng) - 1) * h, dy = (2 * uniform01(rng) - 1) * h;
      const double r2 = dx * dx + dy * dy;
      if (r2 > h * h) continue;
      double px = sx[i] + dx, py = sy[i] + dy;
      box.wrap(px, py);
      const bool in_cell = sites.visit(px, py, [&](int j) {
        if (j == i) return true;
        double ex = px - sx[j], ey = py - sy[j];
        box.min_image<false>(ex, ey);
        return ex * ex + ey * ey >= r2;
      });
      if (!in_cell) continue;
      const bool free =
          rods.visit(px, py, [&](int j) { return j == i || !overlaps(s, i, px, py, j, box); });
      if (!free) continue;
      rods.erase(i, s.x[i], s.y[i]);
      s.x[i] = px;
      s.y[i] = py;
      rods.insert(i, px, py);
      moved = true;
    }
    kept += moved ? 0 : 1;
  }
  return kept;
}

}  // namespace

bool is_ordered(InitialKind kind) {
  switch (kind) {
    case InitialKind::BidisperseStacks:
    case InitialKind::PhaseSeparated:
    case InitialKind::SingleSizeRows:
    case InitialKind::Lattice:
    case InitialKind::LatticeDefect:
    case InitialKind::LatticeRowShifts:
    case InitialKind::LatticeColumnShifts:
      return true;
    default:
      return false;
  }
}

OrderedInfo place_ordered(SystemLayout& L, const Scene& sc) {
  ParticleState& s = L.state;
  const int n = s.size();
  std::mt19937_64 rng(sc.system.seed);
  const Arrangement a = build(sc, L, rng);
  if (a.sites.size() != static_cast<std::size_t>(n))
    throw std::logic_error("place_ordered: arrangement size differs from system.n");

  // Step 2: sites in arrangement order to the particles of their size.
  std::vector<int> site_of(static_cast<std::size_t>(n));
  const bool bi = sc.system.dispersity == Dispersity::Bidisperse;
  int next_small = 0, next_big = 1;
  for (int k = 0; k < n; ++k) {
    int& next =
        !bi ? next_small : (a.sites[static_cast<std::size_t>(k)].big ? next_big : next_small);
    if (next >= n) throw std::logic_error("place_ordered: unequal numbers of big and small rods");
    site_of[static_cast<std::size_t>(next)] = k;
    next += bi ? 2 : 1;
  }
  double hmax = 0;
  for (int i = 0; i < n; ++i) {
    const Site& site = a.sites[static_cast<std::size_t>(site_of[i])];
    s.theta[i] = site.theta;
    s.ux[i] = std::cos(site.theta);
    s.uy[i] = std::sin(site.theta);
    hmax = std::max(hmax, std::hypot(site.tile_hw, site.tile_hh));
  }

  // Step 3.
  OrderedInfo info;
  info.rows = a.rows;
  info.columns = a.columns;
  info.width0 = a.width;
  info.height0 = a.height;
  const double phi = *sc.system.packing_fraction;  // validate(): no system.box here
  const double phi0 = L.total_area / (a.width * a.height);
  const double smin = min_scale(s, a, site_of);
  info.max_packing = phi0 / (smin * smin);
  if (phi > info.max_packing) {
    std::ostringstream m;
    m.precision(6);
    m << "system.packing_fraction = " << phi << ": the " << kind_name(sc) << " arrangement ("
      << a.width << " x " << a.height << " close packed) reaches at most " << info.max_packing
      << " without overlaps; lower system.packing_fraction";
    throw InputError(m.str());
  }
  info.scale = std::max(std::sqrt(phi0 / phi), smin);
  L.lx = info.scale * a.width;
  L.ly = info.scale * a.height;
  expand(s, a, site_of, info.scale);

  // Step 4.
  if (sc.initial.displacement) {
    const std::vector<double> sx = s.x, sy = s.y;
    info.kept_at_site =
        displace(s, sx, sy, L.lx, L.ly, info.scale * hmax, sc.initial.max_attempts, rng);
  }
  if (any_overlap(s, L.lx, L.ly)) throw std::logic_error("place_ordered: overlapping start");
  return info;
}

}  // namespace spheroshear
