// `spheroshear render` and `spheroshear plot` end to end: PNG snapshots of
// the expected pixel size (IHDR), a GIF animation with one image per frame,
// the field overlay from the frame and from analysis/nematic_field.csv, the
// errors (no such frame, no ffmpeg, no script) and plot.py through the CLI.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <utility>

#include "cli_support.hpp"

namespace fs = std::filesystem;
using spheroshear::test::fresh_dir;
using spheroshear::test::run_cli;
using spheroshear::test::slurp;
using spheroshear::test::write_file;

namespace {

const char* kScene = R"([system]
n = 40
packing_fraction = 0.6
asphericity = 4.0
seed = 3

[physics]
shear_rate = 0.01

[run]
strain = 0.5
discard_strain = 0.1
checkpoint_every_strain = 0.5

[output]
timeseries_every_strain = 0.01
trajectory_every_strain = 0.05
)";

bool have_python() {
  return std::system("/usr/bin/python3 -c 'import matplotlib, gsd.hoomd, PIL' > /dev/null 2>&1") == 0;
}

std::uint32_t be32(const std::string& s, std::size_t o) {
  return (std::uint32_t(static_cast<unsigned char>(s[o])) << 24) |
         (std::uint32_t(static_cast<unsigned char>(s[o + 1])) << 16) |
         (std::uint32_t(static_cast<unsigned char>(s[o + 2])) << 8) | std::uint32_t(static_cast<unsigned char>(s[o + 3]));
}

// Width and height from the IHDR chunk of a PNG file, or {0, 0}.
std::pair<unsigned, unsigned> png_size(const fs::path& p) {
  const std::string s = slurp(p);
  if (s.size() < 24 || s.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0 || s.compare(12, 4, "IHDR") != 0) return {0, 0};
  return {be32(s, 16), be32(s, 20)};
}

struct GifInfo {
  bool ok = false;
  unsigned width = 0, height = 0;
  int images = 0;
};

// Walks the GIF block structure: header, logical screen, colour table, then
// extensions and image descriptors (each with its sub-blocks) to the trailer.
GifInfo gif_info(const fs::path& p) {
  const std::string s = slurp(p);
  GifInfo g;
  if (s.size() < 13 || (s.compare(0, 6, "GIF89a") != 0 && s.compare(0, 6, "GIF87a") != 0)) return g;
  auto u8 = [&](std::size_t o) { return static_cast<unsigned>(static_cast<unsigned char>(s[o])); };
  g.width = u8(6) | (u8(7) << 8);
  g.height = u8(8) | (u8(9) << 8);
  std::size_t o = 13;
  if (u8(10) & 0x80) o += 3u << ((u8(10) & 7) + 1);
  auto skip_sub_blocks = [&]() {
    while (o < s.size() && u8(o) != 0) o += u8(o) + 1;
    ++o;
  };
  while (o < s.size()) {
    const unsigned b = u8(o);
    if (b == 0x3B) {
      g.ok = true;
      return g;
    }
    if (b == 0x21) {
      o += 2;
      skip_sub_blocks();
    } else if (b == 0x2C) {
      if (o + 10 > s.size()) return g;
      const unsigned flags = u8(o + 9);
      o += 10;
      if (flags & 0x80) o += 3u << ((flags & 7) + 1);
      ++o;  // LZW minimum code size
      skip_sub_blocks();
      ++g.images;
    } else {
      return g;
    }
  }
  return g;
}

class Render : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fresh_dir("render"));
    write_file(*dir_ / "tiny.toml", kScene);
    const auto r = run_cli("run tiny.toml -o run -q -t 1", *dir_);
    ASSERT_EQ(r.code, 0) << r.output;
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  void SetUp() override {
    if (!have_python()) GTEST_SKIP() << "/usr/bin/python3 lacks matplotlib, gsd or PIL";
  }
  static fs::path* dir_;
};
fs::path* Render::dir_ = nullptr;

TEST_F(Render, SnapshotHasTheExpectedSize) {
  const fs::path& d = *dir_;
  // 8 inches wide at the given dpi; a square box is 8.8 inches high.
  const auto r = run_cli("render run --frame 3 --dpi 100 --out snap", d);
  ASSERT_EQ(r.code, 0) << r.output;
  const fs::path png = d / "snap" / "frame-00003.png";
  ASSERT_TRUE(fs::exists(png)) << r.output;
  EXPECT_EQ(png_size(png), (std::pair<unsigned, unsigned>{800, 880}));
  EXPECT_GT(fs::file_size(png), 20000u);  // particles drawn, not an empty frame
  // The default: the last frame, into RUN_DIR/render, at 150 dpi.
  const auto last = run_cli("render run", d);
  ASSERT_EQ(last.code, 0) << last.output;
  EXPECT_EQ(png_size(d / "run" / "render" / "frame-00010.png"), (std::pair<unsigned, unsigned>{1200, 1320}));
}

TEST_F(Render, AllFramesAndTheField) {
  const fs::path& d = *dir_;
  const auto r = run_cli("render run --all --dpi 40 --out all --field --grid 4", d);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("field: computed from the frame"), std::string::npos) << r.output;
  int pngs = 0;
  for (const auto& e : fs::directory_iterator(d / "all")) {
    ++pngs;
    EXPECT_EQ(png_size(e.path()), (std::pair<unsigned, unsigned>{320, 352})) << e.path();
  }
  EXPECT_EQ(pngs, 11);
  // With the analysis' nematic field, the bars come from its table.
  const auto an = run_cli("analyze run --what nematic_field -q --grid 6", d);
  ASSERT_EQ(an.code, 0) << an.output;
  const auto f = run_cli("render run --frame 4 --dpi 40 --out fld --field", d);
  ASSERT_EQ(f.code, 0) << f.output;
  EXPECT_NE(f.output.find("field: analysis/nematic_field.csv"), std::string::npos) << f.output;
  EXPECT_EQ(png_size(d / "fld" / "frame-00004.png"), (std::pair<unsigned, unsigned>{320, 352}));
}

TEST_F(Render, GifAnimationHasOneImagePerFrame) {
  const fs::path& d = *dir_;
  const auto r = run_cli("render run --animate gif --every 2 --dpi 40 --out anim", d);
  ASSERT_EQ(r.code, 0) << r.output;
  const GifInfo g = gif_info(d / "anim" / "trajectory.gif");
  ASSERT_TRUE(g.ok) << "not a well-formed GIF";
  EXPECT_EQ(g.width, 320u);
  EXPECT_EQ(g.height, 352u);
  EXPECT_EQ(g.images, 6);  // frames 0, 2, ..., 10
}

TEST_F(Render, ErrorsHaveExitCodeTwoAndAMessage) {
  const fs::path& d = *dir_;
  const auto bad = run_cli("render run --frame 30", d);
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("has 11 frames (0..10), no frame 30"), std::string::npos) << bad.output;
  const auto neg = run_cli("render run --frame -12", d);
  EXPECT_EQ(neg.code, 2) << neg.output;
  const auto none = run_cli("render nowhere", d);
  EXPECT_EQ(none.code, 2);
  EXPECT_NE(none.output.find("no such file or directory"), std::string::npos) << none.output;
  fs::create_directories(d / "empty_run");
  const auto notraj = run_cli("render empty_run", d);
  EXPECT_EQ(notraj.code, 2);
  EXPECT_NE(notraj.output.find("no trajectory.gsd"), std::string::npos) << notraj.output;
  if (!fs::exists("/usr/bin/ffmpeg")) {
    const auto mp4 = run_cli("render run --animate mp4", d);
    EXPECT_EQ(mp4.code, 2);
    EXPECT_NE(mp4.output.find("/usr/bin/ffmpeg"), std::string::npos) << mp4.output;
  } else {
    const auto mp4 = run_cli("render run --animate mp4 --dpi 40 --out mp4", d);
    EXPECT_EQ(mp4.code, 0) << mp4.output;
    EXPECT_GT(fs::file_size(d / "mp4" / "trajectory.mp4"), 1000u);
  }
  // A missing scripts directory.
  ::setenv("SPHEROSHEAR_SCRIPTS", (d / "no_scripts").c_str(), 1);
  const auto missing = run_cli("render run", d);
  ::unsetenv("SPHEROSHEAR_SCRIPTS");
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.output.find("render.py not found"), std::string::npos) << missing.output;
}

TEST_F(Render, PlotRunsPlotPy) {
  const fs::path& d = *dir_;
  write_file(d / "tiny2.toml", kScene);
  ASSERT_EQ(run_cli("run tiny2.toml -o run2 -q -t 1", d).code, 0);
  // No analysis yet: plot.py says what to do, with its non-zero exit code.
  const auto before = run_cli("plot run2", d);
  EXPECT_NE(before.code, 0);
  EXPECT_NE(before.output.find("spheroshear analyze"), std::string::npos) << before.output;
  ASSERT_EQ(run_cli("analyze run2 -q", d).code, 0);
  const auto r = run_cli("plot run2 --dpi 50", d);
  ASSERT_EQ(r.code, 0) << r.output;
  int pngs = 0;
  for (const auto& e : fs::directory_iterator(d / "run2" / "plots")) {
    if (e.path().extension() != ".png") continue;
    ++pngs;
    EXPECT_GT(png_size(e.path()).first, 100u) << e.path();
  }
  EXPECT_GE(pngs, 3);
}

}  // namespace
