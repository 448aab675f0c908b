// GSD trajectory files (host/io/gsd.cpp): exact round trips, agreement with the
// reference reader (Debian's python3-gsd through tests/data/check_gsd.py),
// survival of torn and killed writes, growth of index and name list,
// appending, and the errors callers see.
#include "host/io/gsd.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "host/base/errors.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using spheroshear::GsdFrame;
using spheroshear::GsdWriter;
using spheroshear::InputError;
using spheroshear::IoError;

namespace {

const char* kPython = "/usr/bin/python3";

std::string script() {
  return std::string(SPHEROSHEAR_SOURCE_DIR) + "/tests/data/check_gsd.py";
}

// A directory per test so parallel ctest runs never share files.
class Scratch {
 public:
  Scratch() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("spheroshear_gsd_" + std::to_string(::getpid()) + "_" +
            info->test_suite_name() + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  std::string dir() const { return dir_.string(); }

 private:
  fs::path dir_;
};

std::string quote(const std::string& s) { return "'" + s + "'"; }

// Runs check_gsd.py; returns (exit status, combined output).
std::pair<int, std::string> run_python(const std::string& args) {
  const std::string cmd =
      std::string(kPython) + " " + quote(script()) + " " + args + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return {-1, "popen failed"};
  std::string out;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) out += buf;
  const int status = ::pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

std::vector<char> slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<char>(std::istreambuf_iterator<char>(in), {});
}
void dump(const std::string& path, const std::vector<char>& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}
void dump_text(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
}

// Frame k of a deterministic 5-particle trajectory with particles on the box
// edges, a tilt, angles outside (-pi, pi] and float64 extras that float32
// cannot hold.
GsdFrame make_frame(int k, int n_long_extras = 0) {
  GsdFrame f;
  f.step = 1000 * static_cast<std::uint64_t>(k) + 7;
  f.lx = 12.5;
  f.ly = 9.75;
  const double tilts[] = {0.3, 0.45, -0.2};
  f.xy = tilts[k % 3] + 1e-9 * k;
  f.x = {0.0, std::nextafter(f.lx, 0.0), f.lx * 0.5 + 0.1 * k, 1e-9,
         f.lx - 1e-7};
  f.y = {0.0, std::nextafter(f.ly, 0.0), f.ly * 0.25, f.ly - 1e-9,
         3.3 + 0.01 * k};
  f.theta = {0.0, -2.5, 3.141592653589793, 7.0 + k, 1e-3 * k};
  f.type_id = {0, 1, 1, 0, 1};
  f.types = {"disk", "rod"};
  f.type_radius = {0.5, 0.35};
  f.type_half_length = {0.0, 1.25};
  std::vector<double> vel, force, contacts;
  for (int i = 0; i < 5; ++i) {
    vel.push_back(0.1 * i + k / 3.0);
    vel.push_back(-1.0 / (i + 3) - k);
    for (int c = 0; c < 3; ++c) force.push_back(std::sqrt(2.0 + i + c) * (k + 1));
    contacts.push_back(i % 3);
  }
  f.extras = {{"velocity", vel}, {"force", force}, {"contacts", contacts}};
  for (int e = 0; e < n_long_extras; ++e) {
    std::string name = "a_rather_long_per_particle_quantity_name_for_growth_" +
                       std::to_string(e);
    std::vector<double> v;
    for (int i = 0; i < 5; ++i) v.push_back(e + i / 7.0 + k);
    f.extras.emplace_back(name, v);
  }
  f.log_scalars = {{"strain", 0.01 * k + 1.0 / 3.0}, {"energy", -k / 7.0}};
  return f;
}

void expect_same(const GsdFrame& got, const GsdFrame& want, const std::string& where) {
  SCOPED_TRACE(where);
  EXPECT_EQ(got.step, want.step);
  EXPECT_EQ(got.lx, want.lx);
  EXPECT_EQ(got.ly, want.ly);
  EXPECT_EQ(got.xy, want.xy);
  EXPECT_EQ(got.x, want.x);
  EXPECT_EQ(got.y, want.y);
  EXPECT_EQ(got.theta, want.theta);
  EXPECT_EQ(got.type_id, want.type_id);
  EXPECT_EQ(got.types, want.types);
  EXPECT_EQ(got.type_radius, want.type_radius);
  EXPECT_EQ(got.type_half_length, want.type_half_length);
  EXPECT_EQ(got.extras, want.extras);
  EXPECT_EQ(got.log_scalars, want.log_scalars);
}

// The schema's box, written out independently of host/io/gsd.cpp: centred, with
// x shifted by a multiple of lx into [-lx/2 + xy*y, lx/2 + xy*y).
std::array<double, 3> hoomd_position(double x, double y, const GsdFrame& f) {
  const double yh = y - f.ly / 2;
  const double xh = x - f.lx / 2;
  const double lo = -f.lx / 2 + f.xy * yh;
  return {xh - f.lx * std::floor((xh - lo) / f.lx), yh, 0.0};
}

json expected_frame(const GsdFrame& f) {
  json j;
  j["step"] = f.step;
  j["box"] = {f.lx, f.ly, 1.0, f.xy, 0.0, 0.0};
  j["N"] = f.x.size();
  j["types"] = f.types;
  j["radius"] = f.type_radius;
  j["half_length"] = f.type_half_length;
  j["typeid"] = f.type_id;
  json pos = json::array(), quat = json::array(), diam = json::array();
  std::vector<double> p64;
  for (std::size_t i = 0; i < f.x.size(); ++i) {
    const auto h = hoomd_position(f.x[i], f.y[i], f);
    pos.push_back({h[0], h[1], h[2]});
    quat.push_back({std::cos(f.theta[i] / 2), 0.0, 0.0, std::sin(f.theta[i] / 2)});
    diam.push_back(2 * f.type_radius[f.type_id[i]]);
    p64.push_back(f.x[i]);
    p64.push_back(f.y[i]);
  }
  j["position"] = pos;
  j["orientation"] = quat;
  j["diameter"] = diam;
  json log;
  log["particles/position_f64"] = p64;
  log["particles/theta_f64"] = f.theta;
  log["configuration/box_f64"] = {f.lx, f.ly, f.xy};
  for (const auto& [name, values] : f.extras) log["particles/" + name] = values;
  for (const auto& [name, value] : f.log_scalars) log[name] = {value};
  j["log"] = log;
  return j;
}

// Writes the expectation for `frames` and asks the reference reader.
void expect_python_agrees(const Scratch& s, const std::string& gsd,
                          const std::vector<GsdFrame>& frames,
                          bool types_only_in_frame0 = true) {
  json e;
  e["frames"] = json::array();
  for (const auto& f : frames) e["frames"].push_back(expected_frame(f));
  e["types_only_in_frame0"] = types_only_in_frame0;
  const std::string expected = s.path("expected.json");
  dump_text(expected, e.dump());
  const auto [status, out] = run_python("check " + quote(gsd) + " " + quote(expected));
  EXPECT_EQ(status, 0) << "check_gsd.py failed (is python3-gsd installed for "
                       << kPython << "?):\n" << out;
}

std::vector<GsdFrame> write_frames(const std::string& path, int count,
                                   int n_long_extras = 0) {
  std::vector<GsdFrame> frames;
  GsdWriter w(path, true);
  for (int k = 0; k < count; ++k) {
    frames.push_back(make_frame(k, n_long_extras));
    w.write_frame(frames.back());
  }
  EXPECT_EQ(w.frames(), static_cast<std::uint64_t>(count));
  return frames;
}

std::uint64_t header_u64(const std::vector<char>& bytes, std::size_t offset) {
  std::uint64_t v = 0;
  std::memcpy(&v, bytes.data() + offset, sizeof v);
  return v;
}

}  // namespace

TEST(GsdRoundTrip, ThreeFramesReadBackExactly) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  const auto frames = write_frames(path, 3);
  EXPECT_EQ(spheroshear::gsd_frame_count(path), 3u);
  for (int k = 0; k < 3; ++k)
    expect_same(spheroshear::read_gsd_frame(path, k), frames[k],
                "frame " + std::to_string(k));
  expect_same(spheroshear::read_gsd_frame(path, -1), frames[2], "frame -1");
  expect_same(spheroshear::read_gsd_frame(path, -3), frames[0], "frame -3");
}

TEST(GsdRoundTrip, OutOfRangeCoordinatesAreWrappedWithLeesEdwardsShift) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  GsdFrame f = make_frame(0);
  f.xy = 0.25;
  // One box height up: the Lees-Edwards image sits xy*ly further in x.
  f.x[2] = 3.0 + f.xy * f.ly;
  f.y[2] = 2.0 + f.ly;
  f.x[3] = -1.0;  // left of the box
  f.y[3] = 4.0;
  {
    GsdWriter w(path, true);
    w.write_frame(f);
  }
  const GsdFrame r = spheroshear::read_gsd_frame(path, 0);
  EXPECT_NEAR(r.x[2], 3.0, 1e-12);
  EXPECT_NEAR(r.y[2], 2.0, 1e-12);
  EXPECT_NEAR(r.x[3], f.lx - 1.0, 1e-12);
  EXPECT_EQ(r.y[3], 4.0);
  EXPECT_EQ(r.x[0], f.x[0]);  // in-box positions stay bit-exact
}

// Points just inside the far edges are left bit for bit (x * (1 / 0.9)
// rounds to 1 for x = nextafter(0.9, 0), so wrapping by the inverse length
// would move them to a tiny negative coordinate), and points a rounding
// error or a denormal below y = 0 land inside the box.
TEST(GsdRoundTrip, BoxEdgesStayInsideAndInsidePointsBitExact) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  GsdFrame f = make_frame(0);
  f.lx = 0.9;
  f.ly = 0.9;
  f.xy = 0.25;
  const double below = std::nextafter(0.9, 0.0);
  f.x = {below, 0.3, 0.3, 0.3, 0.3};
  f.y = {0.3, below, -1e-300, -std::numeric_limits<double>::denorm_min(), -1e-17};
  {
    GsdWriter w(path, true);
    w.write_frame(f);
  }
  const GsdFrame r = spheroshear::read_gsd_frame(path, 0);
  EXPECT_EQ(r.x[0], below);
  EXPECT_EQ(r.y[0], 0.3);
  EXPECT_EQ(r.x[1], 0.3);
  EXPECT_EQ(r.y[1], below);
  for (std::size_t i = 0; i < r.x.size(); ++i) {
    SCOPED_TRACE("particle " + std::to_string(i));
    EXPECT_GE(r.x[i], 0.0);
    EXPECT_LT(r.x[i], f.lx);
    EXPECT_GE(r.y[i], 0.0);
    EXPECT_LT(r.y[i], f.ly);
  }
}

TEST(GsdPython, ReferenceReaderSeesSchemaContent) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  const auto frames = write_frames(path, 3);
  expect_python_agrees(s, path, frames);
}

TEST(GsdPython, ReaderTakesFilesWrittenByGsdHoomd) {
  Scratch s;
  const std::string path = s.path("py.gsd");
  // Float32-exact values; frame 1 repeats typeid and types, so gsd.hoomd
  // leaves them (and particles/charge_like) to frame 0.
  json spec;
  spec["types"] = {"A", "B"};
  spec["type_shapes"] = json::array(
      {json{{"type", "Sphere"}, {"diameter", 1.0}},
       json{{"type", "Polygon"}, {"rounding_radius", 0.25},
            {"vertices", {{-1.0, 0.0}, {1.0, 0.0}}}}});
  const double t0[] = {0.5, -2.0, 3.0}, t1[] = {1.0, 0.25, -3.0};
  auto quats = [](const double* t) {
    json q = json::array();
    for (int i = 0; i < 3; ++i) q.push_back({std::cos(t[i] / 2), 0, 0, std::sin(t[i] / 2)});
    return q;
  };
  json f0, f1;
  f0["step"] = 5;
  f0["box"] = {10.0, 8.0, 1.0, 0.5, 0.0, 0.0};
  f0["typeid"] = {0, 1, 1};
  f0["position"] = {{0.5, 1.0, 0.0}, {6.0, 3.5, 0.0}, {-6.5, -3.0, 0.0}};
  f0["orientation"] = quats(t0);
  f0["log"] = {{"particles/charge_like", {0.1, 0.2, 0.3}}, {"energy", {1.5}}};
  f1 = f0;
  f1["step"] = 9;
  f1["position"] = {{-4.5, -4.0, 0.0}, {0.0, 0.0, 0.0}, {1.25, 2.5, 0.0}};
  f1["orientation"] = quats(t1);
  f1["log"] = {{"energy", {2.5}}};
  spec["frames"] = {f0, f1};
  const std::string spec_path = s.path("spec.json");
  dump_text(spec_path, spec.dump());
  const auto [status, out] = run_python("write " + quote(path) + " " + quote(spec_path));
  ASSERT_EQ(status, 0) << out;

  ASSERT_EQ(spheroshear::gsd_frame_count(path), 2u);
  const GsdFrame a = spheroshear::read_gsd_frame(path, 0);
  const GsdFrame b = spheroshear::read_gsd_frame(path, 1);
  for (const GsdFrame* f : {&a, &b}) {
    EXPECT_EQ(f->lx, 10.0);
    EXPECT_EQ(f->ly, 8.0);
    EXPECT_EQ(f->xy, 0.5);
    EXPECT_EQ(f->types, (std::vector<std::string>{"A", "B"}));
    EXPECT_EQ(f->type_radius, (std::vector<double>{0.5, 0.25}));
    EXPECT_EQ(f->type_half_length, (std::vector<double>{0.0, 1.0}));
    EXPECT_EQ(f->type_id, (std::vector<std::uint32_t>{0, 1, 1}));
    ASSERT_EQ(f->extras.size(), 1u);
    EXPECT_EQ(f->extras[0].first, "charge_like");
    EXPECT_EQ(f->extras[0].second, (std::vector<double>{0.1, 0.2, 0.3}));
  }
  EXPECT_EQ(a.step, 5u);
  EXPECT_EQ(b.step, 9u);
  // Back from the centred tilted box into [0, lx) x [0, ly).
  EXPECT_EQ(a.x, (std::vector<double>{5.5, 1.0, 8.5}));
  EXPECT_EQ(a.y, (std::vector<double>{5.0, 7.5, 1.0}));
  EXPECT_EQ(b.x, (std::vector<double>{0.5, 5.0, 6.25}));
  EXPECT_EQ(b.y, (std::vector<double>{0.0, 4.0, 6.5}));
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(a.theta[i], t0[i], 1e-6);
    EXPECT_NEAR(b.theta[i], t1[i], 1e-6);
  }
  EXPECT_EQ(a.log_scalars, (std::vector<std::pair<std::string, double>>{{"energy", 1.5}}));
  EXPECT_EQ(b.log_scalars, (std::vector<std::pair<std::string, double>>{{"energy", 2.5}}));
}

TEST(GsdAppend, ReopeningContinuesTheFile) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  auto frames = write_frames(path, 2);
  {
    GsdWriter w(path, false);
    EXPECT_EQ(w.frames(), 2u);
    frames.push_back(make_frame(2));
    w.write_frame(frames.back());
    EXPECT_EQ(w.frames(), 3u);
  }
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 3u);
  for (int k = 0; k < 3; ++k)
    expect_same(spheroshear::read_gsd_frame(path, k), frames[k],
                "frame " + std::to_string(k));
  expect_python_agrees(s, path, frames, /*types_only_in_frame0=*/true);

  // truncate = true starts over; appending to a missing file creates it.
  {
    GsdWriter w(path, true);
    EXPECT_EQ(w.frames(), 0u);
  }
  EXPECT_EQ(spheroshear::gsd_frame_count(path), 0u);
  const std::string fresh = s.path("fresh.gsd");
  {
    GsdWriter w(fresh, false);
    EXPECT_EQ(w.frames(), 0u);
    w.write_frame(frames[0]);
  }
  expect_same(spheroshear::read_gsd_frame(fresh, 0), frames[0], "fresh");
}

TEST(GsdAppend, ChangedTypesAreWrittenAgain) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  GsdFrame a = make_frame(0), b = make_frame(1);
  b.types = {"small", "long"};
  b.type_radius = {0.5, 0.375};
  b.type_half_length = {0.0, 2.0};
  {
    GsdWriter w(path, true);
    w.write_frame(a);
    w.write_frame(b);
  }
  expect_same(spheroshear::read_gsd_frame(path, 0), a, "frame 0");
  expect_same(spheroshear::read_gsd_frame(path, 1), b, "frame 1");
  expect_python_agrees(s, path, {a, b}, /*types_only_in_frame0=*/false);
}

TEST(GsdGrowth, IndexAndNameListMoveToTheEnd) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  // 23 long extra names overflow the 1024-byte name list in frame 0, and
  // 40 frames of ~35 entries overflow the 128-entry index several times.
  const auto frames = write_frames(path, 40, 20);
  const auto bytes = slurp(path);
  EXPECT_GT(header_u64(bytes, 8), 256u) << "index never grew";
  EXPECT_GT(header_u64(bytes, 16), 128u) << "index never grew";
  EXPECT_NE(header_u64(bytes, 24), 256u + 128u * 32u) << "name list never moved";
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 40u);
  for (int k = 0; k < 40; ++k)
    expect_same(spheroshear::read_gsd_frame(path, k), frames[k],
                "frame " + std::to_string(k));
  expect_python_agrees(s, path, frames);
}

TEST(GsdCrash, GarbageAfterLastCommitIsIgnoredAndAppendContinues) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  auto frames = write_frames(path, 2);
  // A torn third write: chunk bytes reached the file, no index entry did.
  auto bytes = slurp(path);
  for (int i = 0; i < 777; ++i) bytes.push_back(static_cast<char>((i * 37 + 11) & 0xFF));
  dump(path, bytes);
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 2u);
  for (int k = 0; k < 2; ++k)
    expect_same(spheroshear::read_gsd_frame(path, k), frames[k],
                "frame " + std::to_string(k));
  expect_python_agrees(s, path, frames);

  {
    GsdWriter w(path, false);
    EXPECT_EQ(w.frames(), 2u);
    frames.push_back(make_frame(2));
    w.write_frame(frames.back());
  }
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 3u);
  expect_same(spheroshear::read_gsd_frame(path, 2), frames[2], "appended");
  expect_python_agrees(s, path, frames);
  // The torn bytes were cut off before appending: the file is the one an
  // uninterrupted writer makes, byte for byte (what makes a resumed run's
  // trajectory identical to an uninterrupted run's).
  const std::string straight = s.path("straight.gsd");
  write_frames(straight, 3);
  EXPECT_TRUE(slurp(path) == slurp(straight));
}

TEST(GsdCrash, FrameWithoutIndexEntriesIsInvisible) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  auto frames = write_frames(path, 3);
  // Undo just the index entries of frame 2: what a crash after its data,
  // before its entries, leaves behind.
  auto bytes = slurp(path);
  const std::uint64_t index = header_u64(bytes, 8);
  int zeroed = 0;
  for (std::uint64_t e = index; header_u64(bytes, e + 16) != 0; e += 32)
    if (header_u64(bytes, e) == 2) {
      std::memset(bytes.data() + e, 0, 32);
      ++zeroed;
    }
  ASSERT_GT(zeroed, 10);
  dump(path, bytes);
  frames.pop_back();
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 2u);
  for (int k = 0; k < 2; ++k)
    expect_same(spheroshear::read_gsd_frame(path, k), frames[k],
                "frame " + std::to_string(k));
  expect_python_agrees(s, path, frames);

  {
    GsdWriter w(path, false);
    EXPECT_EQ(w.frames(), 2u);
    frames.push_back(make_frame(5));
    w.write_frame(frames.back());
  }
  expect_same(spheroshear::read_gsd_frame(path, 2), frames[2], "rewritten");
  expect_python_agrees(s, path, frames);
}

TEST(GsdCrash, TornFrameWithNewNamesLeavesNoOrphanNames) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  auto frames = write_frames(path, 2);
  const auto committed = slurp(path);
  GsdFrame extra = make_frame(2);
  extra.extras.emplace_back("only_in_frame_2", std::vector<double>(5, 0.125));
  {
    GsdWriter w(path, false);
    w.write_frame(extra);
  }
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 3u);
  expect_same(spheroshear::read_gsd_frame(path, 2), extra, "frame 2");
  // Everything of frame 2 but its last step, the header write. Names or
  // entries written in place would show here as a third frame or as a
  // log/ name gsd.hoomd 2.7 trips over when it reads frame 1.
  auto bytes = slurp(path);
  std::memcpy(bytes.data(), committed.data(), 256);
  dump(path, bytes);
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 2u);
  for (int k = 0; k < 2; ++k)
    expect_same(spheroshear::read_gsd_frame(path, k), frames[k],
                "frame " + std::to_string(k));
  expect_python_agrees(s, path, frames);
}

TEST(GsdCrash, KilledWriterLeavesEveryCommittedFrame) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    try {
      GsdWriter w(path, true);
      for (int k = 0; k < 5000; ++k) w.write_frame(make_frame(k));
    } catch (...) {
      ::_exit(3);
    }
    ::pause();
    ::_exit(0);
  }
  // Kill it mid-stream once the index has grown at least once.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  std::uint64_t seen = 0;
  int status = 0;
  while (seen < 12 && std::chrono::steady_clock::now() < deadline) {
    ASSERT_EQ(::waitpid(child, &status, WNOHANG), 0)
        << "writer died early, status " << status;
    try {
      seen = spheroshear::gsd_frame_count(path);
    } catch (const std::exception&) {
      // Not created yet, or caught between two writes.
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  ::kill(child, SIGKILL);
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "writer exited early, status " << status;
  ASSERT_GE(seen, 12u) << "writer too slow";

  const std::uint64_t count = spheroshear::gsd_frame_count(path);
  ASSERT_GE(count, seen);
  std::printf("killed writer left %llu frames\n", static_cast<unsigned long long>(count));
  std::vector<GsdFrame> frames;
  for (std::uint64_t k = 0; k < count; ++k) {
    frames.push_back(make_frame(static_cast<int>(k)));
    expect_same(spheroshear::read_gsd_frame(path, static_cast<std::int64_t>(k)),
                frames.back(), "frame " + std::to_string(k));
  }
  expect_python_agrees(s, path, frames);
  {
    GsdWriter w(path, false);
    ASSERT_EQ(w.frames(), count);
    frames.push_back(make_frame(static_cast<int>(count)));
    w.write_frame(frames.back());
  }
  expect_same(spheroshear::read_gsd_frame(path, -1), frames.back(), "appended");
}

TEST(GsdErrors, NonGsdFileIsInputError) {
  Scratch s;
  const std::string text = s.path("notes.txt");
  std::string junk;
  for (int i = 0; i < 40; ++i) junk += "this is not a GSD file at all\n";
  dump_text(text, junk);
  const std::string tiny = s.path("tiny.gsd");
  dump_text(tiny, "GSD");
  for (const std::string& p : {text, tiny}) {
    try {
      spheroshear::read_gsd_frame(p, 0);
      ADD_FAILURE() << "no error for " << p;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("not a GSD file"), std::string::npos);
    }
    EXPECT_THROW(spheroshear::gsd_frame_count(p), InputError);
    EXPECT_THROW(GsdWriter(p, false), InputError);  // never clobbered
  }
  EXPECT_EQ(slurp(text).size(), junk.size());
}

TEST(GsdErrors, UnwritableOrMissingPathIsIoError) {
  Scratch s;
  const std::string bad = "/nonexistent_spheroshear_dir/sub/t.gsd";
  try {
    GsdWriter w(bad, true);
    ADD_FAILURE() << "no error";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
  }
  EXPECT_THROW(GsdWriter(s.dir(), true), IoError);  // a directory
  EXPECT_THROW(spheroshear::read_gsd_frame(s.path("missing.gsd"), 0), IoError);
  EXPECT_THROW(spheroshear::gsd_frame_count(s.path("missing.gsd")), IoError);
}

TEST(GsdErrors, MissingChunkIsInputErrorNamingIt) {
  Scratch s;
  const std::string path = s.path("nobox.gsd");
  const auto [status, out] = run_python("write-no-box " + quote(path));
  ASSERT_EQ(status, 0) << out;
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 1u);
  try {
    spheroshear::read_gsd_frame(path, 0);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    EXPECT_NE(what.find("configuration/box"), std::string::npos) << what;
  }
}

TEST(GsdErrors, CutShortFileAndBadFrameIndexAreInputErrors) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  write_frames(path, 2);
  EXPECT_THROW(spheroshear::read_gsd_frame(path, 2), InputError);
  EXPECT_THROW(spheroshear::read_gsd_frame(path, -3), InputError);
  auto bytes = slurp(path);
  bytes.resize(bytes.size() - 10);  // last chunk of frame 1 loses its tail
  dump(path, bytes);
  EXPECT_THROW(spheroshear::read_gsd_frame(path, 0), InputError);
}

TEST(GsdErrors, InvalidFrameIsRejectedAndLeavesTheFileUsable) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  GsdWriter w(path, true);
  w.write_frame(make_frame(0));
  GsdFrame bad = make_frame(1);
  bad.type_id[3] = 7;
  EXPECT_THROW(w.write_frame(bad), InputError);
  bad = make_frame(1);
  bad.extras[0].second.pop_back();  // not a multiple of N
  EXPECT_THROW(w.write_frame(bad), InputError);
  bad = make_frame(1);
  bad.extras.emplace_back("position_f64", std::vector<double>(10, 0.0));
  EXPECT_THROW(w.write_frame(bad), InputError);
  EXPECT_EQ(spheroshear::gsd_frame_count(path), 1u);
  w.write_frame(make_frame(1));
  EXPECT_EQ(w.frames(), 2u);
  expect_same(spheroshear::read_gsd_frame(path, 1), make_frame(1), "after rejects");
}

// ------------------------------------------------- files from elsewhere
//
// A minimal GSD 2.0 file builder, independent of host/io/gsd.cpp, so the reader
// can be shown files no spheroshear writer would produce: other schemas,
// wrong sizes, torn frames, NaN. Layout: header, name list, index, data.

namespace {

struct RawChunk {
  std::uint64_t frame;
  std::string name;
  std::uint8_t type;  // GSD type id: 1 uint8 ... 3 uint32, 5 int8, 9 float, 10 double
  std::uint64_t n;
  std::uint32_t m;
  std::vector<unsigned char> bytes;
};

template <class T>
RawChunk raw(std::uint64_t frame, const std::string& name, std::uint8_t type, std::uint64_t n,
             std::uint32_t m, const std::vector<T>& v) {
  RawChunk c{frame, name, type, n, m, std::vector<unsigned char>(v.size() * sizeof(T))};
  if (!v.empty()) std::memcpy(c.bytes.data(), v.data(), c.bytes.size());
  return c;
}

RawChunk raw_strings(std::uint64_t frame, const std::string& name, const std::vector<std::string>& s) {
  std::size_t w = 0;
  for (const auto& t : s) w = std::max(w, t.size() + 1);
  std::vector<char> b(s.size() * w, 0);
  for (std::size_t i = 0; i < s.size(); ++i) std::memcpy(b.data() + i * w, s[i].data(), s[i].size());
  return raw(frame, name, 5, s.size(), static_cast<std::uint32_t>(w), b);
}

template <class T>
void put_raw(std::vector<unsigned char>& b, std::size_t at, T v) {
  std::memcpy(b.data() + at, &v, sizeof v);
}

// `spare`: empty index slots after the entries.
std::vector<char> build_gsd(const std::vector<RawChunk>& chunks, std::uint64_t spare = 1) {
  std::vector<std::string> names;
  auto id_of = [&](const std::string& n) {
    auto it = std::find(names.begin(), names.end(), n);
    if (it == names.end()) {
      names.push_back(n);
      return names.size() - 1;
    }
    return static_cast<std::size_t>(it - names.begin());
  };
  struct E { std::uint64_t frame; std::uint16_t id; const RawChunk* c; };
  std::vector<E> entries;
  std::uint64_t frames = 0;
  for (const auto& c : chunks) {
    entries.push_back({c.frame, static_cast<std::uint16_t>(id_of(c.name)), &c});
    frames = std::max(frames, c.frame + 1);
  }
  std::sort(entries.begin(), entries.end(), [](const E& a, const E& b) {
    return a.frame != b.frame ? a.frame < b.frame : a.id < b.id;
  });
  std::string nl;
  for (const auto& n : names) nl += n + '\0';
  nl.push_back('\0');
  const std::size_t nl_bytes = (nl.size() + 63) / 64 * 64;
  const std::uint64_t alloc = std::max<std::uint64_t>(entries.size(), frames) + spare;
  const std::size_t nl_at = 256, ix_at = nl_at + nl_bytes, data_at = ix_at + alloc * 32;
  std::vector<unsigned char> b(data_at, 0);
  put_raw<std::uint64_t>(b, 0, 0x65DF65DF65DF65DFULL);
  put_raw<std::uint64_t>(b, 8, ix_at);
  put_raw<std::uint64_t>(b, 16, alloc);
  put_raw<std::uint64_t>(b, 24, nl_at);
  put_raw<std::uint64_t>(b, 32, nl_bytes / 64);
  put_raw<std::uint32_t>(b, 40, (1u << 16) | 4u);
  put_raw<std::uint32_t>(b, 44, 2u << 16);
  std::memcpy(b.data() + 48, "elsewhere", 9);
  std::memcpy(b.data() + 112, "hoomd", 5);
  std::memcpy(b.data() + nl_at, nl.data(), nl.size());
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const E& e = entries[i];
    const std::size_t at = ix_at + 32 * i;
    put_raw<std::uint64_t>(b, at, e.frame);
    put_raw<std::uint64_t>(b, at + 8, e.c->n);
    put_raw<std::int64_t>(b, at + 16, static_cast<std::int64_t>(b.size()));
    put_raw<std::uint32_t>(b, at + 24, e.c->m);
    put_raw<std::uint16_t>(b, at + 28, e.id);
    b[at + 30] = e.c->type;
    b.insert(b.end(), e.c->bytes.begin(), e.c->bytes.end());
  }
  return std::vector<char>(b.begin(), b.end());
}

const char* kSphere = R"({"type": "Sphere", "diameter": 1.0})";

// One frame of two disks in a 4 x 3 box, as another hoomd-schema writer
// would store it (float32 only, no float64 extras).
std::vector<RawChunk> elsewhere_frame(std::uint64_t frame) {
  return {raw(frame, "configuration/box", 9, 6, 1, std::vector<float>{4, 3, 1, 0, 0, 0}),
          raw(frame, "particles/N", 3, 1, 1, std::vector<std::uint32_t>{2}),
          raw_strings(frame, "particles/types", {"A"}),
          raw_strings(frame, "particles/type_shapes", {kSphere}),
          raw(frame, "particles/position", 9, 2, 3, std::vector<float>{-1, 0.5f, 0, 1.5f, -1, 0})};
}

void replace(std::vector<RawChunk>& cs, RawChunk c) {
  for (auto& x : cs)
    if (x.name == c.name && x.frame == c.frame) {
      x = std::move(c);
      return;
    }
  cs.push_back(std::move(c));
}

// Reading frame `frame` of `bytes` fails with InputError whose message holds
// every one of `parts` (and the path).
void expect_rejected(const std::vector<char>& bytes, std::int64_t frame,
                     const std::vector<std::string>& parts) {
  Scratch s;
  const std::string path = s.path("elsewhere.gsd");
  dump(path, bytes);
  try {
    (void)spheroshear::read_gsd_frame(path, frame);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(path), std::string::npos) << what;
    for (const auto& p : parts) EXPECT_NE(what.find(p), std::string::npos) << "'" << p << "' in: " << what;
  }
}

}  // namespace

TEST(GsdElsewhere, MinimalFloatOnlyFileReads) {
  Scratch s;
  const std::string path = s.path("elsewhere.gsd");
  auto cs = elsewhere_frame(0);
  auto f1 = elsewhere_frame(1);
  cs.push_back(f1[4]);  // frame 1: positions only, the rest from frame 0
  dump(path, build_gsd(cs));
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 2u);
  const GsdFrame f = spheroshear::read_gsd_frame(path, -1);
  EXPECT_EQ(f.lx, 4.0);
  EXPECT_EQ(f.ly, 3.0);
  EXPECT_EQ(f.x, (std::vector<double>{1.0, 3.5}));
  EXPECT_EQ(f.y, (std::vector<double>{2.0, 0.5}));
  EXPECT_EQ(f.types, std::vector<std::string>{"A"});
  EXPECT_EQ(f.type_radius, std::vector<double>{0.5});
}

TEST(GsdElsewhere, WrongSchemaNamesFileFrameAndChunk) {
  {  // a missing per-particle chunk
    auto cs = elsewhere_frame(0);
    cs.pop_back();
    expect_rejected(build_gsd(cs), 0, {"frame 0", "lacks chunk particles/position"});
  }
  {  // a missing frame-level chunk
    auto cs = elsewhere_frame(0);
    cs.erase(cs.begin() + 1);
    expect_rejected(build_gsd(cs), 0, {"frame 0", "lacks chunk particles/N"});
  }
  {  // positions as float64
    auto cs = elsewhere_frame(0);
    replace(cs, raw(0, "particles/position", 10, 2, 3, std::vector<double>(6, 0.0)));
    expect_rejected(build_gsd(cs), 0, {"frame 0 chunk particles/position", "float64", "float32"});
  }
  {  // two columns instead of three
    auto cs = elsewhere_frame(0);
    replace(cs, raw(0, "particles/position", 9, 2, 2, std::vector<float>(4, 0.0f)));
    expect_rejected(build_gsd(cs), 0, {"frame 0 chunk particles/position", "2 x 2", "expected 2 x 3"});
  }
  {  // particles/N as a uint64
    auto cs = elsewhere_frame(0);
    replace(cs, raw(0, "particles/N", 4, 1, 1, std::vector<std::uint64_t>{2}));
    expect_rejected(build_gsd(cs), 0, {"frame 0 chunk particles/N", "uint64", "uint32"});
  }
  {  // no type names at all, but a shape: must not index past the types
    auto cs = elsewhere_frame(0);
    replace(cs, raw(0, "particles/types", 5, 0, 0, std::vector<char>{}));
    expect_rejected(build_gsd(cs), 0, {"frame 0 chunk particles/types", "at least one type"});
  }
  {  // a type id beyond the type list
    auto cs = elsewhere_frame(0);
    cs.push_back(raw(0, "particles/typeid", 3, 2, 1, std::vector<std::uint32_t>{0, 3}));
    expect_rejected(build_gsd(cs), 0, {"frame 0 chunk particles/typeid", "particle 1 has type 3"});
  }
}

TEST(GsdElsewhere, SizeMismatchesNameFrameAndChunk) {
  {  // N says 3, the positions hold 2 rows
    auto cs = elsewhere_frame(0);
    replace(cs, raw(0, "particles/N", 3, 1, 1, std::vector<std::uint32_t>{3}));
    expect_rejected(build_gsd(cs), 0, {"frame 0 chunk particles/position", "2 rows but particles/N = 3"});
  }
  {  // N = 2^32 - 1: rejected by the chunk sizes, before any allocation of N
    auto cs = elsewhere_frame(0);
    replace(cs, raw(0, "particles/N", 3, 1, 1, std::vector<std::uint32_t>{0xFFFFFFFFu}));
    expect_rejected(build_gsd(cs), 0, {"particles/position", "particles/N = 4294967295"});
  }
  {  // frame 1 changes N and brings no positions: frame 0's do not fit
    auto cs = elsewhere_frame(0);
    cs.push_back(raw(1, "particles/N", 3, 1, 1, std::vector<std::uint32_t>{5}));
    expect_rejected(build_gsd(cs), 1, {"frame 1 lacks chunk particles/position", "particles/N = 5"});
  }
  {  // orientations of frame 0 with 2 rows, positions of frame 1 with 3 rows
    auto cs = elsewhere_frame(0);
    cs.push_back(raw(0, "particles/orientation", 9, 2, 4, std::vector<float>{1, 0, 0, 0, 1, 0, 0, 0}));
    cs.push_back(raw(1, "particles/N", 3, 1, 1, std::vector<std::uint32_t>{3}));
    cs.push_back(raw(1, "particles/position", 9, 3, 3, std::vector<float>(9, 0.0f)));
    cs.push_back(raw(1, "particles/orientation", 9, 2, 4, std::vector<float>{1, 0, 0, 0, 1, 0, 0, 0}));
    expect_rejected(build_gsd(cs), 1, {"frame 1 chunk particles/orientation", "2 rows but particles/N = 3"});
  }
}

TEST(GsdElsewhere, OffsetsBeyondTheFileAndTornLastFrame) {
  auto cs = elsewhere_frame(0);
  for (auto& c : elsewhere_frame(1)) cs.push_back(c);
  const auto whole = build_gsd(cs);
  {  // a kill while the last chunk was being written: its bytes are cut
    auto torn = whole;
    torn.resize(torn.size() - 7);
    expect_rejected(torn, 0, {"frame 1", "chunk particles/position", "beyond the end of the file",
                              "torn last frame"});
  }
  {  // an entry whose offset points past the end
    auto bad = whole;
    const std::size_t ix = header_u64(bad, 8) + 32 * 1;  // frame 0's second entry
    const std::int64_t far = 1 << 30;
    std::memcpy(bad.data() + ix + 16, &far, sizeof far);
    expect_rejected(bad, 0, {"index entry 1", "frame 0", "beyond the end of the file"});
  }
  {  // a row count whose byte size overflows 64 bits
    auto bad = whole;
    const std::size_t ix = header_u64(bad, 8);
    const std::uint64_t rows = ~std::uint64_t{0} / 2;
    std::memcpy(bad.data() + ix + 8, &rows, sizeof rows);
    expect_rejected(bad, 0, {"index entry 0", "frame 0", "do not fit in 64 bits"});
  }
}

TEST(GsdElsewhere, NonFiniteValuesAreRejectedNamingTheParticle) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  {
    auto cs = elsewhere_frame(0);
    replace(cs, raw(0, "particles/position", 9, 2, 3, std::vector<float>{0, 0, 0, 1, nan, 0}));
    expect_rejected(build_gsd(cs), 0, {"frame 0 chunk particles/position", "particle 1", "non-finite y"});
  }
  {
    auto cs = elsewhere_frame(0);
    cs.push_back(raw(0, "log/particles/position_f64", 10, 2, 2,
                     std::vector<double>{0.5, std::numeric_limits<double>::infinity(), 1, 1}));
    expect_rejected(build_gsd(cs), 0, {"frame 0 chunk log/particles/position_f64", "particle 0", "non-finite y"});
  }
  {
    auto cs = elsewhere_frame(0);
    cs.push_back(raw(0, "particles/orientation", 9, 2, 4, std::vector<float>{1, 0, 0, 0, nan, 0, 0, nan}));
    expect_rejected(build_gsd(cs), 0, {"frame 0 chunk particles/orientation", "particle 1", "non-finite"});
  }
  {
    auto cs = elsewhere_frame(0);
    cs.push_back(raw(0, "log/configuration/box_f64", 10, 3, 1,
                     std::vector<double>{std::numeric_limits<double>::infinity(), 3, 0}));
    expect_rejected(build_gsd(cs), 0, {"frame 0 chunk log/configuration/box_f64", "invalid box"});
  }
  {  // finite, but so far outside the box that wrapping overflows
    auto cs = elsewhere_frame(0);
    cs.push_back(raw(0, "log/configuration/box_f64", 10, 3, 1, std::vector<double>{4, 1, 1e300}));
    cs.push_back(raw(0, "log/particles/position_f64", 10, 2, 2, std::vector<double>{0, 1e300, 1, 1}));
    expect_rejected(build_gsd(cs), 0,
                    {"frame 0 chunk log/particles/position_f64", "particle 0", "outside the box"});
  }
}

// Found by tests/fuzz/fuzz_gsd: an index with garbage after its first empty
// slot reads fine (readers stop there), but entries appended in place made
// the garbage the next entry and the whole file unreadable.
TEST(GsdElsewhere, AppendingOverGarbageAfterTheLastEntryKeepsTheFileReadable) {
  Scratch s;
  const std::string path = s.path("t.gsd");
  write_frames(path, 1);
  auto bytes = slurp(path);
  std::uint64_t ix = 0, alloc = 0;
  std::memcpy(&ix, bytes.data() + 8, 8);
  std::memcpy(&alloc, bytes.data() + 16, 8);
  std::uint64_t used = 0;  // entries before the first empty slot
  for (std::int64_t loc = 1; used < alloc; ++used) {
    std::memcpy(&loc, bytes.data() + ix + 32 * used + 16, 8);
    if (loc == 0) break;
  }
  ASSERT_LT(used + 1, alloc);
  for (std::size_t at = ix + 32 * (used + 1); at < ix + 32 * alloc; ++at) bytes[at] = '\xAB';
  dump(path, bytes);
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 1u);  // invisible to readers
  {
    GsdWriter w(path, false);  // frame 1 brings no new names: entries go in place
    w.write_frame(make_frame(1));
  }
  ASSERT_EQ(spheroshear::gsd_frame_count(path), 2u);
  expect_same(spheroshear::read_gsd_frame(path, 0), make_frame(0), "frame 0");
  expect_same(spheroshear::read_gsd_frame(path, 1), make_frame(1), "appended");
}
