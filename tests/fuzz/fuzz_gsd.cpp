// Fuzz target: the GSD reader (host/io/gsd.cpp), and the appending writer that
// opens existing files.
//
// Each input is written to a scratch file and read as a GSD file: the frame
// count, then frames 0, 1, the last and -1. A frame that reads must be
// self-consistent (array lengths, type ids, finite box and coordinates),
// and must survive a write and read again unchanged. Finally a valid frame
// is appended to the input file (the resume path) and must read back.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "host/io/gsd.hpp"
#include "tests/fuzz/fuzz_support.hpp"

using namespace spheroshear;

namespace {

bool same_bits(double a, double b) { return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b); }
bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0);
}

void check_frame(const GsdFrame& f, const std::string& where) {
  const std::size_t n = f.x.size();
  if (f.y.size() != n || f.theta.size() != n || f.type_id.size() != n)
    fuzz::bug(where + ": per-particle arrays of different lengths");
  if (f.types.empty() && n > 0) fuzz::bug(where + ": particles without types");
  if (f.type_radius.size() != f.types.size() || f.type_half_length.size() != f.types.size())
    fuzz::bug(where + ": type arrays of different lengths");
  for (std::size_t t = 0; t < f.types.size(); ++t)
    if (!(f.type_radius[t] > 0) || !std::isfinite(f.type_radius[t]) || !(f.type_half_length[t] >= 0) ||
        !std::isfinite(f.type_half_length[t]))
      fuzz::bug(where + ": invalid type size accepted");
  if (!(f.lx > 0) || !(f.ly > 0) || !std::isfinite(f.lx) || !std::isfinite(f.ly) || !std::isfinite(f.xy))
    fuzz::bug(where + ": invalid box accepted");
  for (std::size_t i = 0; i < n; ++i) {
    if (f.type_id[i] >= f.types.size()) fuzz::bug(where + ": type id out of range accepted");
    if (!std::isfinite(f.x[i]) || !std::isfinite(f.y[i]) || !std::isfinite(f.theta[i]))
      fuzz::bug(where + ": non-finite coordinate accepted");
  }
  for (const auto& [name, v] : f.extras)
    if (n == 0 || v.empty() || v.size() % n != 0) fuzz::bug(where + ": extra '" + name + "' of a bad size");
}

bool inside(const GsdFrame& f) {
  for (std::size_t i = 0; i < f.x.size(); ++i)
    if (!(f.x[i] >= 0 && f.x[i] < f.lx && f.y[i] >= 0 && f.y[i] < f.ly)) return false;
  return true;
}

// read -> write -> read gives the same frame (positions only when inside
// the box: the writer wraps them).
void round_trip(const GsdFrame& f, const std::string& copy) {
  bool written = fuzz::guarded("GsdWriter on a frame that was read", [&] {
    GsdWriter w(copy, true);
    w.write_frame(f);
  });
  if (!written) return;
  GsdFrame g;
  try {
    g = read_gsd_frame(copy, 0);
  } catch (const std::exception& e) {
    fuzz::bug(std::string("a rewritten frame cannot be read: ") + e.what());
  }
  bool ok = g.step == f.step && same_bits(g.lx, f.lx) && same_bits(g.ly, f.ly) && same_bits(g.xy, f.xy) &&
            same_bits(g.theta, f.theta) && g.type_id == f.type_id && g.types == f.types &&
            same_bits(g.type_radius, f.type_radius) && same_bits(g.type_half_length, f.type_half_length) &&
            g.extras.size() == f.extras.size() && g.log_scalars.size() == f.log_scalars.size();
  if (ok && inside(f)) ok = same_bits(g.x, f.x) && same_bits(g.y, f.y);
  for (std::size_t k = 0; ok && k < f.extras.size(); ++k)
    ok = g.extras[k].first == f.extras[k].first && same_bits(g.extras[k].second, f.extras[k].second);
  for (std::size_t k = 0; ok && k < f.log_scalars.size(); ++k)
    ok = g.log_scalars[k].first == f.log_scalars[k].first &&
         same_bits(g.log_scalars[k].second, f.log_scalars[k].second);
  if (!ok) fuzz::bug("a frame changes when written and read again");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static fuzz::ScratchFiles scratch{{fuzz::scratch_path("in.gsd"), fuzz::scratch_path("copy.gsd")}};
  const std::string& path = scratch.paths[0];
  fuzz::write_bytes(path, data, size);
  std::uint64_t frames = 0;
  if (!fuzz::guarded("gsd_frame_count", [&] { frames = gsd_frame_count(path); })) return 0;
  std::vector<std::int64_t> which = {0, 1, -1};
  if (frames > 2) which.push_back(static_cast<std::int64_t>(frames - 1));
  bool tripped = false;
  for (std::int64_t k : which) {
    GsdFrame f;
    if (!fuzz::guarded("read_gsd_frame", [&] { f = read_gsd_frame(path, k); })) continue;
    if (k >= static_cast<std::int64_t>(frames)) fuzz::bug("read a frame beyond the frame count");
    check_frame(f, "frame " + std::to_string(k));
    if (!tripped) {
      round_trip(f, scratch.paths[1]);
      tripped = true;
    }
  }

  // Appending (spheroshear resume rewrites trajectories this way).
  GsdFrame add;
  add.step = 7;
  add.lx = 10;
  add.ly = 8;
  add.xy = 0.25;
  add.x = {1.5, 9.25};
  add.y = {0.5, 7.75};
  add.theta = {0.3, -1.2};
  add.type_id = {0, 1};
  add.types = {"small", "big"};
  add.type_radius = {0.5, 0.7};
  add.type_half_length = {2.0, 2.8};
  std::uint64_t before = 0;
  if (!fuzz::guarded("GsdWriter append", [&] {
        GsdWriter w(path, false);
        before = w.frames();
        w.write_frame(add);
      }))
    return 0;
  GsdFrame back;
  try {
    if (gsd_frame_count(path) != before + 1) fuzz::bug("appending did not add one frame");
    back = read_gsd_frame(path, -1);
  } catch (const std::exception& e) {
    fuzz::bug(std::string("the appended frame cannot be read: ") + e.what());
  }
  if (back.x != add.x || back.y != add.y || back.theta != add.theta || back.type_id != add.type_id ||
      back.types != add.types || back.type_radius != add.type_radius ||
      back.type_half_length != add.type_half_length || back.lx != add.lx || back.xy != add.xy)
    fuzz::bug("the appended frame reads back different");
  return 0;
}
