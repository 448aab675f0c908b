// Unit tests of host/scene/scene.cpp: parsing, defaults, validation, overrides and
// the resolved-scene writer (docs/scene.md).
#include "host/scene/scene.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <set>
#include <sstream>
#include <variant>
#include <string>
#include <vector>

#include <unistd.h>

#include "host/base/errors.hpp"

namespace spheroshear {
namespace {

// ---------------------------------------------------------------- helpers ---

std::uint64_t bits(double x) { return std::bit_cast<std::uint64_t>(x); }

// Field-by-field equality, doubles compared bit for bit.
void expect_same(const Scene& a, const Scene& b) {
  EXPECT_EQ(a.system.n, b.system.n);
  ASSERT_EQ(a.system.packing_fraction.has_value(), b.system.packing_fraction.has_value());
  if (a.system.packing_fraction) {
    EXPECT_EQ(bits(*a.system.packing_fraction), bits(*b.system.packing_fraction));
  }
  ASSERT_EQ(a.system.box.has_value(), b.system.box.has_value());
  if (a.system.box) {
    EXPECT_EQ(bits((*a.system.box)[0]), bits((*b.system.box)[0]));
    EXPECT_EQ(bits((*a.system.box)[1]), bits((*b.system.box)[1]));
  }
  EXPECT_EQ(bits(a.system.aspect_ratio_xy), bits(b.system.aspect_ratio_xy));
  EXPECT_EQ(bits(a.system.asphericity), bits(b.system.asphericity));
  EXPECT_EQ(a.system.dispersity, b.system.dispersity);
  EXPECT_EQ(bits(a.system.size_ratio), bits(b.system.size_ratio));
  EXPECT_EQ(a.system.seed, b.system.seed);
  EXPECT_EQ(a.initial.kind, b.initial.kind);
  EXPECT_EQ(a.initial.file, b.initial.file);
  EXPECT_EQ(a.initial.frame, b.initial.frame);
  EXPECT_EQ(a.initial.max_attempts, b.initial.max_attempts);
  EXPECT_EQ(bits(a.physics.shear_rate), bits(b.physics.shear_rate));
  EXPECT_EQ(a.physics.contact, b.physics.contact);
  EXPECT_EQ(a.physics.precision, b.physics.precision);
  EXPECT_EQ(a.integrator.method, b.integrator.method);
  EXPECT_EQ(bits(a.integrator.dt), bits(b.integrator.dt));
  EXPECT_EQ(bits(a.neighbor.skin), bits(b.neighbor.skin));
  EXPECT_EQ(bits(a.run.strain), bits(b.run.strain));
  EXPECT_EQ(bits(a.run.discard_strain), bits(b.run.discard_strain));
  EXPECT_EQ(bits(a.run.checkpoint_every_strain), bits(b.run.checkpoint_every_strain));
  EXPECT_EQ(bits(a.output.timeseries_every_strain), bits(b.output.timeseries_every_strain));
  EXPECT_EQ(bits(a.output.trajectory_every_strain), bits(b.output.trajectory_every_strain));
  EXPECT_EQ(a.output.per_particle, b.output.per_particle);
  EXPECT_EQ(a.sample.observables, b.sample.observables);
  EXPECT_EQ(bits(a.sample.every_strain), bits(b.sample.every_strain));
  ASSERT_EQ(a.sample.from_strain.has_value(), b.sample.from_strain.has_value());
  if (a.sample.from_strain) {
    EXPECT_EQ(bits(*a.sample.from_strain), bits(*b.sample.from_strain));
  }
  EXPECT_EQ(bits(a.sample.bin_width), bits(b.sample.bin_width));
  EXPECT_EQ(bits(a.sample.window), bits(b.sample.window));
  EXPECT_EQ(bits(a.sample.strip_width), bits(b.sample.strip_width));
  EXPECT_EQ(bits(a.sample.strain_window), bits(b.sample.strain_window));
  EXPECT_EQ(a.sample.grid, b.sample.grid);
}

// to_toml -> parse_scene must give the same scene, and writing it again the
// same text.
void expect_round_trip(const Scene& s) {
  const std::string text = to_toml(s);
  Scene back;
  try {
    back = parse_scene(text, s.source);
  } catch (const InputError& e) {
    FAIL() << "to_toml output does not parse: " << e.what() << "\n" << text;
  }
  SCOPED_TRACE(text);
  expect_same(s, back);
  EXPECT_EQ(to_toml(back), text);
}

// The InputError message of parsing `text` (with `overrides`), or "" after
// recording a failure when it parses.
std::string error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    parse_scene(text, "scene.toml", overrides);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError for:\n" << text;
  return "";
}

std::string validate_error(const Scene& s) {
  try {
    validate(s);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "validate() accepted an invalid scene";
  return "";
}

// Passes when `needle` occurs in `hay`; the failure shows both.
::testing::AssertionResult Contains(const std::string& hay, const std::string& needle) {
  if (hay.find(needle) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\n  message: " << hay << "\n  lacks:   " << needle;
}
#define EXPECT_CONTAINS(hay, needle) EXPECT_TRUE(Contains((hay), (needle)))

// ------------------------------------------------------------- defaults ---

TEST(Scene, DefaultSceneParsesAndValidates) {
  const Scene s = parse_scene(default_scene_toml(), "<built-in>");
  EXPECT_NO_THROW(validate(s));
  EXPECT_EQ(s.source, "<built-in>");
  EXPECT_EQ(s.system.n, 512);
  ASSERT_TRUE(s.system.packing_fraction.has_value());
  EXPECT_EQ(*s.system.packing_fraction, 0.85);
  EXPECT_FALSE(s.system.box.has_value());
  EXPECT_EQ(s.system.aspect_ratio_xy, 1.0);
  EXPECT_EQ(s.system.asphericity, 4.0);
  EXPECT_EQ(s.system.dispersity, Dispersity::Bidisperse);
  EXPECT_EQ(s.system.size_ratio, 1.4);
  EXPECT_EQ(s.system.seed, 1u);
  EXPECT_EQ(s.initial.kind, InitialKind::Random);
  EXPECT_EQ(s.physics.shear_rate, 2e-3);
  EXPECT_EQ(s.physics.contact, ContactLaw::Harmonic);
  EXPECT_EQ(s.physics.precision, Precision::Double);
  EXPECT_EQ(s.integrator.method, Method::Heun);
  EXPECT_EQ(s.integrator.dt, 0.02);
  EXPECT_EQ(s.neighbor.skin, 0.3);
  EXPECT_EQ(s.run.strain, 20.0);
  EXPECT_EQ(s.run.discard_strain, 4.0);
  EXPECT_EQ(s.run.checkpoint_every_strain, 1.0);
  EXPECT_EQ(s.output.timeseries_every_strain, 0.02);
  EXPECT_EQ(s.output.trajectory_every_strain, 0.5);
  EXPECT_TRUE(s.output.per_particle.empty());
}

TEST(Scene, EmptyTextGivesStructDefaults) {
  const Scene s = parse_scene("", "empty.toml");
  expect_same(s, Scene{});
  EXPECT_EQ(s.source, "empty.toml");
  ASSERT_TRUE(s.system.packing_fraction.has_value());
  EXPECT_EQ(*s.system.packing_fraction, 0.905);
  EXPECT_NO_THROW(validate(Scene{}));
}

TEST(Scene, IntegerAcceptedForFloat) {
  const Scene s = parse_scene("[run]\nstrain = 5\ndiscard_strain = 0\n[physics]\nshear_rate = 0\n",
                              "scene.toml");
  EXPECT_EQ(s.run.strain, 5.0);
  EXPECT_EQ(s.run.discard_strain, 0.0);
  EXPECT_EQ(s.physics.shear_rate, 0.0);
}

TEST(Scene, DottedKeysAndInlineTablesAreTheSameKeys) {
  const Scene s = parse_scene("integrator.dt = 0.01\nphysics = { contact = \"hertz\" }\n", "x");
  EXPECT_EQ(s.integrator.dt, 0.01);
  EXPECT_EQ(s.physics.contact, ContactLaw::Hertz);
}

TEST(Scene, ToStringSpellings) {
  EXPECT_STREQ(to_string(Dispersity::Monodisperse), "monodisperse");
  EXPECT_STREQ(to_string(Dispersity::Bidisperse), "bidisperse");
  EXPECT_STREQ(to_string(ContactLaw::Harmonic), "harmonic");
  EXPECT_STREQ(to_string(ContactLaw::Hertz), "hertz");
  EXPECT_STREQ(to_string(Method::Euler), "euler");
  EXPECT_STREQ(to_string(Method::Heun), "heun");
  EXPECT_STREQ(to_string(InitialKind::Random), "random");
  EXPECT_STREQ(to_string(InitialKind::File), "file");
}

// ------------------------------------------------------------ round trip ---

TEST(SceneRoundTrip, DefaultScenes) {
  expect_round_trip(parse_scene(default_scene_toml(), "<built-in>"));
  expect_round_trip(Scene{});
}

TEST(SceneRoundTrip, WritesEveryKey) {
  Scene with_box;
  with_box.system.packing_fraction.reset();
  with_box.system.box = std::array<double, 2>{30.0, 20.0};
  for (const Scene& s : {Scene{}, with_box}) {
    const std::string text = to_toml(s);
    for (const char* section : {"[system]", "[initial]", "[physics]", "[integrator]",
                                "[neighbor]", "[run]", "[output]", "[sample]"})
      EXPECT_CONTAINS(text, std::string("\n") + section + "\n");
    for (const char* key : {"n", "aspect_ratio_xy", "asphericity", "dispersity", "size_ratio",
                            "seed", "kind", "file", "frame", "max_attempts", "shear_rate",
                            "contact", "method", "dt", "skin", "strain", "discard_strain",
                            "checkpoint_every_strain", "timeseries_every_strain",
                            "trajectory_every_strain", "per_particle", "observables",
                            "every_strain", "bin_width", "window", "strip_width", "strain_window",
                            "grid"})
      EXPECT_CONTAINS(text, std::string("\n") + key + " = ") << key;
    EXPECT_EQ(text.find("\nbox = ") != std::string::npos, s.system.box.has_value());
    EXPECT_EQ(text.find("\npacking_fraction = ") != std::string::npos,
              !s.system.box.has_value());
  }
}

TEST(SceneRoundTrip, AwkwardDoublesAreExact) {
  Scene s;
  s.source = "awkward.toml";
  s.system.n = 7;
  s.system.dispersity = Dispersity::Monodisperse;
  s.system.packing_fraction = 1.0 / 3.0;
  s.system.aspect_ratio_xy = 0.1 + 0.2;  // 0.30000000000000004
  s.system.asphericity = 1e-5;
  s.system.size_ratio = std::nextafter(1.0, 2.0);
  s.system.seed = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());
  s.initial.kind = InitialKind::File;
  s.initial.file = "dir with space/\"quoted\"\\back\tslash\xc3\xa9.gsd";
  s.initial.frame = 17;
  s.initial.max_attempts = 3;
  s.physics.shear_rate = -0.0;
  s.physics.contact = ContactLaw::Hertz;
  s.physics.precision = Precision::Mixed;
  s.integrator.method = Method::Euler;
  s.integrator.dt = 0.1;
  s.neighbor.skin = std::numeric_limits<double>::denorm_min();
  s.run.strain = std::numeric_limits<double>::max();
  s.run.discard_strain = 123456789012345680000.0;  // integral, > 2^63
  s.run.checkpoint_every_strain = 2.0 / 3.0;
  s.output.timeseries_every_strain = 1e-300;
  s.output.trajectory_every_strain = 0.0;
  s.output.per_particle = {"angular_velocity", "force", "torque", "velocity"};
  ASSERT_NO_THROW(validate(s));
  expect_round_trip(s);

  const std::string text = to_toml(s);
  EXPECT_CONTAINS(text, "\ndt = 0.1\n");
  EXPECT_CONTAINS(text, "\nprecision = \"mixed\"\n");
  EXPECT_CONTAINS(text, "\nasphericity = 1e-5\n");
  EXPECT_CONTAINS(text, "\npacking_fraction = 0.3333333333333333\n");
  EXPECT_CONTAINS(text, "\ntrajectory_every_strain = 0.0\n");
}

TEST(SceneRoundTrip, BoxInsteadOfPackingFraction) {
  Scene s;
  s.system.packing_fraction.reset();
  s.system.box = std::array<double, 2>{100.0 / 3.0, std::sqrt(2.0)};
  s.system.aspect_ratio_xy = 2.5;
  expect_round_trip(s);
  const Scene back = parse_scene(to_toml(s), "x");
  EXPECT_FALSE(back.system.packing_fraction.has_value());
}

TEST(SceneRoundTrip, RandomBitPatterns) {
  std::mt19937_64 rng(12345);
  auto positive = [&] {
    for (;;) {
      const double x = std::bit_cast<double>(rng() & 0x7fffffffffffffffULL);
      if (std::isfinite(x) && x > 0) return x;
    }
  };
  auto below = [&](double hi) {
    for (;;) {
      const double x = positive();
      if (x < hi) return x;
    }
  };
  for (int i = 0; i < 500; ++i) {
    Scene s;
    s.system.n = static_cast<std::int64_t>(rng() % 100000) * 2 + 2;
    if (i % 2) {
      s.system.packing_fraction = below(1.2);
    } else {
      s.system.packing_fraction.reset();
      s.system.box = std::array<double, 2>{positive(), positive()};
    }
    s.system.aspect_ratio_xy = positive();
    s.system.asphericity = positive();
    s.system.size_ratio = 1.0 + below(1.0);
    s.system.seed = rng() >> 1;
    s.physics.shear_rate = positive();
    s.integrator.dt = positive();
    s.neighbor.skin = positive();
    s.run.discard_strain = below(1e300);
    s.run.strain = s.run.discard_strain * 1.5;
    s.run.checkpoint_every_strain = positive();
    s.output.timeseries_every_strain = positive();
    s.output.trajectory_every_strain = positive();
    ASSERT_NO_THROW(validate(s)) << i;
    expect_round_trip(s);
    if (::testing::Test::HasFailure()) {
      ADD_FAILURE() << "iteration " << i;
      break;
    }
  }
}

// ---------------------------------------------------------- type errors ---

TEST(SceneErrors, FloatForIntegerKey) {
  const std::string text =
      "# a scene\n"        // 1
      "[system]\n"         // 2
      "n = 512.0\n";       // 3
  const std::string msg = error_of(text);
  EXPECT_CONTAINS(msg, "scene.toml:3: system.n: must be an integer") << msg;
  EXPECT_CONTAINS(msg, "512.0") << msg;

  EXPECT_CONTAINS(error_of("[system]\nseed = 1.5\n"), "scene.toml:2: system.seed:");
  EXPECT_CONTAINS(error_of("\n[initial]\n\nframe = -1.0\n"), "scene.toml:4: initial.frame:");
  EXPECT_CONTAINS(error_of("[initial]\nmax_attempts = 1e6\n"),
              "scene.toml:2: initial.max_attempts: must be an integer");
}

TEST(SceneErrors, WrongTypes) {
  const std::string text =
      "[integrator]\n"         // 1
      "method = \"heun\"\n"    // 2
      "dt = \"0.02\"\n";       // 3
  const std::string msg = error_of(text);
  EXPECT_CONTAINS(msg, "scene.toml:3: integrator.dt: must be a number (got string \"0.02\")")
      << msg;
  EXPECT_CONTAINS(error_of("[physics]\nshear_rate = true\n"),
              "scene.toml:2: physics.shear_rate: must be a number (got boolean true)");
  EXPECT_CONTAINS(error_of("[physics]\ncontact = 1\n"),
              "scene.toml:2: physics.contact: must be");
  EXPECT_CONTAINS(error_of("[initial]\nfile = 3\n"),
              "scene.toml:2: initial.file: must be a string");
  EXPECT_CONTAINS(error_of("[system]\nbox = [1, 2, 3]\n"),
              "scene.toml:2: system.box: must be an array of two numbers");
  EXPECT_CONTAINS(error_of("[system]\nbox = [1, \"2\"]\n"),
              "scene.toml:2: system.box: must be an array of two numbers");
  EXPECT_CONTAINS(error_of("[system]\nbox = 4\n"), "scene.toml:2: system.box:");
  EXPECT_CONTAINS(error_of("system = 3\n"), "scene.toml:1: system: must be a table");
  EXPECT_CONTAINS(error_of("[output]\nper_particle = \"force\"\n"),
              "scene.toml:2: output.per_particle: must be an array of strings");
  EXPECT_CONTAINS(error_of("[output]\nper_particle = [\"force\", 3]\n"),
              "scene.toml:2: output.per_particle: entries must be strings");
}

TEST(SceneErrors, BadEnumValueWithSuggestion) {
  const std::string msg = error_of("\n[physics]\ncontact = \"hertzz\"\n");
  EXPECT_CONTAINS(msg, "scene.toml:3: physics.contact: must be \"harmonic\" or \"hertz\"")
      << msg;
  EXPECT_CONTAINS(msg, "did you mean \"hertz\"?") << msg;
  EXPECT_CONTAINS(error_of("[integrator]\nmethod = \"rk4\"\n"),
              "scene.toml:2: integrator.method: must be \"euler\", \"heun\" or \"adaptive\"");
  EXPECT_CONTAINS(error_of("[system]\ndispersity = \"poly\"\n"),
              "scene.toml:2: system.dispersity:");
  EXPECT_CONTAINS(error_of("[initial]\nkind = \"gsd\"\n"), "scene.toml:2: initial.kind:");
}

TEST(SceneErrors, SyntaxErrorHasLine) {
  const std::string msg = error_of("[system]\nn = 4\nasphericity = \n");
  EXPECT_CONTAINS(msg, "scene.toml:3: TOML syntax error") << msg;
}

// --------------------------------------------------------- unknown keys ---

TEST(SceneErrors, UnknownKeyWithSuggestion) {
  const std::string text =
      "[physics]\n"             // 1
      "contact = \"hertz\"\n"   // 2
      "\n"                      // 3
      "shear_rat = 1e-3\n";     // 4
  const std::string msg = error_of(text);
  EXPECT_CONTAINS(msg,
              "scene.toml:4: physics.shear_rat: unknown key (did you mean "
                        "physics.shear_rate?)")
      << msg;

  // A key of another section.
  const std::string msg2 = error_of("[physics]\ndt = 0.01\n");
  EXPECT_CONTAINS(msg2, "scene.toml:2: physics.dt: unknown key (did you mean integrator.dt?)")
      << msg2;
  // A transposition.
  EXPECT_CONTAINS(error_of("[system]\nsede = 3\n"), "did you mean system.seed?");
  // Nothing close: no suggestion.
  const std::string msg3 = error_of("[run]\ncompletely_unrelated = 1\n");
  EXPECT_CONTAINS(msg3, "scene.toml:2: run.completely_unrelated: unknown key") << msg3;
  EXPECT_EQ(msg3.find("did you mean"), std::string::npos) << msg3;
  // A key outside any section.
  EXPECT_CONTAINS(error_of("n = 4\n"),
              "scene.toml:1: n: unknown key (did you mean system.n?)");
}

TEST(SceneErrors, UnknownSectionWithSuggestion) {
  const std::string msg = error_of("[system]\nn = 4\n[physcs]\nshear_rate = 1e-3\n");
  EXPECT_CONTAINS(msg, "scene.toml:3: [physcs]: unknown section (did you mean [physics]?)")
      << msg;
}

TEST(SceneErrors, FirstUnknownKeyInFileOrderIsReported) {
  const std::string text =
      "[system]\n"   // 1
      "zz = 1\n"     // 2
      "aa = 1\n";    // 3
  EXPECT_CONTAINS(error_of(text), "scene.toml:2: system.zz:");
}

// ------------------------------------------------- box / packing_fraction ---

TEST(SceneErrors, BoxAndPackingFractionTogether) {
  const std::string text =
      "[system]\n"                  // 1
      "packing_fraction = 0.8\n"    // 2
      "n = 16\n"                    // 3
      "box = [10.0, 10.0]\n";       // 4
  const std::string msg = error_of(text);
  EXPECT_CONTAINS(msg, "scene.toml:4: system.box: cannot be given together with "
                             "system.packing_fraction (line 2)")
      << msg;
}

TEST(Scene, BoxClearsDefaultPackingFraction) {
  const Scene s = parse_scene("[system]\nbox = [12, 8.5]\n", "x");
  EXPECT_FALSE(s.system.packing_fraction.has_value());
  ASSERT_TRUE(s.system.box.has_value());
  EXPECT_EQ((*s.system.box)[0], 12.0);
  EXPECT_EQ((*s.system.box)[1], 8.5);
}

TEST(SceneErrors, BoxEntries) {
  EXPECT_CONTAINS(error_of("[system]\n\nbox = [10, -1]\n"),
              "scene.toml:3: system.box: entries must be > 0");
  EXPECT_CONTAINS(error_of("[system]\nbox = [0, 1]\n"),
              "scene.toml:2: system.box: entries must be > 0");
  EXPECT_CONTAINS(error_of("[system]\nbox = [nan, 1]\n"),
              "scene.toml:2: system.box: entries must be finite");
}

// --------------------------------------------------------- value errors ---

TEST(SceneErrors, OddNBidisperse) {
  const std::string text =
      "[system]\n"                      // 1
      "dispersity = \"bidisperse\"\n"   // 2
      "n = 511\n";                      // 3
  const std::string msg = error_of(text);
  EXPECT_CONTAINS(msg, "scene.toml:3: system.n: must be even") << msg;
  EXPECT_CONTAINS(msg, "511") << msg;
  // Monodisperse: odd is fine.
  EXPECT_EQ(parse_scene("[system]\ndispersity = \"monodisperse\"\nn = 511\n", "x").system.n, 511);
}

TEST(SceneErrors, NegativeDt) {
  const std::string text =
      "[system]\n"               // 1
      "n = 16\n"                 // 2
      "\n"                       // 3
      "[integrator]\n"           // 4
      "dt = -0.01\n";            // 5
  EXPECT_EQ(error_of(text), "scene.toml:5: integrator.dt: must be > 0 (got -0.01)");
  EXPECT_CONTAINS(error_of("[integrator]\ndt = 0\n"),
              "scene.toml:2: integrator.dt: must be > 0 (got 0)");
}

TEST(SceneErrors, NaNAndInfRejected) {
  EXPECT_CONTAINS(error_of("[integrator]\ndt = nan\n"),
              "scene.toml:2: integrator.dt: must be finite (got nan)");
  EXPECT_CONTAINS(error_of("[physics]\n\nshear_rate = inf\n"),
              "scene.toml:3: physics.shear_rate: must be finite (got inf)");
  EXPECT_CONTAINS(error_of("[system]\npacking_fraction = -inf\n"),
              "scene.toml:2: system.packing_fraction: must be finite");
  EXPECT_CONTAINS(error_of("[system]\nasphericity = +nan\n"),
              "scene.toml:2: system.asphericity: must be finite");
  EXPECT_CONTAINS(error_of("[run]\nstrain = inf\n"), "scene.toml:2: run.strain: must be finite");
  EXPECT_CONTAINS(error_of("[output]\ntrajectory_every_strain = nan\n"),
              "scene.toml:2: output.trajectory_every_strain: must be finite");
  EXPECT_CONTAINS(error_of("", {"neighbor.skin=nan"}),
              "--set neighbor.skin: must be finite");
}

struct RangeCase {
  const char* text;      // a one-key scene; the key is on line 2
  const char* expected;  // substring of the message
};

TEST(SceneErrors, Ranges) {
  const RangeCase cases[] = {
      {"[system]\nn = 0\n", "scene.toml:2: system.n: must be >= 1"},
      {"[system]\npacking_fraction = 1.2\n", "scene.toml:2: system.packing_fraction: must be in (0, 1.2)"},
      {"[system]\npacking_fraction = 0\n", "scene.toml:2: system.packing_fraction: must be in (0, 1.2)"},
      {"[system]\naspect_ratio_xy = 0\n", "scene.toml:2: system.aspect_ratio_xy: must be > 0"},
      {"[system]\nasphericity = -0.5\n", "scene.toml:2: system.asphericity: must be >= 0"},
      {"[system]\nsize_ratio = 0.9\n", "scene.toml:2: system.size_ratio: must be >= 1"},
      {"[system]\nseed = -1\n", "scene.toml:2: system.seed: must be >= 0"},
      {"[initial]\nframe = -2\n", "scene.toml:2: initial.frame: must be >= -1"},
      {"[initial]\nmax_attempts = 0\n", "scene.toml:2: initial.max_attempts: must be >= 1"},
      {"[initial]\nkind = \"file\"\n", "scene.toml:2: initial.file: must name a file"},
      {"[physics]\nshear_rate = -1e-3\n", "scene.toml:2: physics.shear_rate: must be >= 0"},
      {"[neighbor]\nskin = 0\n", "scene.toml:2: neighbor.skin: must be > 0"},
      {"[run]\nstrain = 0\n", "scene.toml:2: run.strain: must be > 0"},
      {"[run]\ndiscard_strain = -1\n", "scene.toml:2: run.discard_strain: must be >= 0"},
      {"[run]\ndiscard_strain = 10\n", "scene.toml:2: run.discard_strain: must be < run.strain"},
      {"[run]\nstrain = 1.5\n", "scene.toml:2: run.discard_strain: must be < run.strain"},
      {"[run]\ncheckpoint_every_strain = 0\n", "scene.toml:2: run.checkpoint_every_strain: must be > 0"},
      {"[output]\ntimeseries_every_strain = 0\n", "scene.toml:2: output.timeseries_every_strain: must be > 0"},
      {"[output]\ntrajectory_every_strain = -1\n", "scene.toml:2: output.trajectory_every_strain: must be >= 0"},
  };
  for (const auto& c : cases) {
    const std::string msg = error_of(c.text);
    EXPECT_CONTAINS(msg, c.expected) << "scene:\n" << c.text;
  }
  // Edge values that are allowed.
  const Scene ok = parse_scene(
      "[system]\npacking_fraction = 1.19\nasphericity = 0\nsize_ratio = 1\n"
      "[initial]\nkind = \"file\"\nfile = \"start.gsd\"\nframe = -1\nmax_attempts = 1\n"
      "[physics]\nshear_rate = 0\n[output]\ntrajectory_every_strain = 0\n",
      "x");
  EXPECT_EQ(ok.initial.file, "start.gsd");
  EXPECT_EQ(ok.physics.shear_rate, 0.0);
}

TEST(SceneErrors, PerParticleValidation) {
  EXPECT_EQ(parse_scene("[output]\nper_particle = [\"torque\", \"force\"]\n", "x").output.per_particle,
            (std::vector<std::string>{"torque", "force"}));
  const std::string msg = error_of("[output]\n\nper_particle = [\"force\", \"torqe\"]\n");
  EXPECT_CONTAINS(msg, "scene.toml:3: output.per_particle: unknown name \"torqe\" "
                             "(did you mean \"torque\"?)")
      << msg;
  EXPECT_CONTAINS(msg, "angular_velocity") << msg;  // lists the allowed names
  EXPECT_CONTAINS(error_of("[output]\nper_particle = [\"velocity\", \"velocity\"]\n"),
              "scene.toml:2: output.per_particle: \"velocity\" is given more than once");
  EXPECT_CONTAINS(error_of("[output]\nper_particle = [\"Force\"]\n"),
              "output.per_particle: unknown name \"Force\"");
}

// ------------------------------------------------------------ overrides ---

TEST(SceneOverrides, Good) {
  const Scene s = parse_scene(default_scene_toml(), "<built-in>",
                              {"physics.shear_rate=1e-4", "output.per_particle=[\"force\"]",
                               "physics.contact=hertz", "integrator.method=\"euler\"",
                               " system.n = 64 ", "initial.file=start.gsd", "system.seed=7"});
  EXPECT_EQ(s.physics.shear_rate, 1e-4);
  EXPECT_EQ(s.output.per_particle, std::vector<std::string>{"force"});
  EXPECT_EQ(s.physics.contact, ContactLaw::Hertz);
  EXPECT_EQ(s.integrator.method, Method::Euler);
  EXPECT_EQ(s.system.n, 64);
  EXPECT_EQ(s.initial.file, "start.gsd");
  EXPECT_EQ(s.system.seed, 7u);
  // Untouched keys keep the file's values.
  EXPECT_EQ(*s.system.packing_fraction, 0.85);
  EXPECT_EQ(s.integrator.dt, 0.02);
}

TEST(SceneOverrides, QuotedAndBareStringsAgree) {
  const Scene a = parse_scene("", "x", {"physics.contact=hertz"});
  const Scene b = parse_scene("", "x", {"physics.contact=\"hertz\""});
  EXPECT_EQ(a.physics.contact, ContactLaw::Hertz);
  EXPECT_EQ(b.physics.contact, ContactLaw::Hertz);
}

TEST(SceneOverrides, LaterWinsAndBoxReplacesPackingFraction) {
  const Scene s = parse_scene(default_scene_toml(), "x",
                              {"integrator.dt=0.01", "integrator.dt=0.005", "system.box=[20, 10]"});
  EXPECT_EQ(s.integrator.dt, 0.005);
  EXPECT_FALSE(s.system.packing_fraction.has_value());
  ASSERT_TRUE(s.system.box.has_value());
  EXPECT_EQ((*s.system.box)[0], 20.0);

  const Scene t = parse_scene("[system]\nbox = [5, 5]\n", "x", {"system.packing_fraction=0.7"});
  EXPECT_FALSE(t.system.box.has_value());
  EXPECT_EQ(*t.system.packing_fraction, 0.7);
}

TEST(SceneOverrides, ValidationSeesOverrides) {
  // The file alone is invalid (odd n), the override makes it valid.
  EXPECT_EQ(parse_scene("[system]\nn = 5\n", "x", {"system.n=6"}).system.n, 6);
  // The file is valid, the override makes it invalid: the override is named.
  EXPECT_CONTAINS(error_of("[system]\nn = 6\n", {"system.n=5"}),
              "--set system.n: must be even");
}

TEST(SceneOverrides, Bad) {
  EXPECT_CONTAINS(error_of("", {"physics.shear_rat=1e-4"}),
              "--set physics.shear_rat: unknown key (did you mean physics.shear_rate?)");
  EXPECT_CONTAINS(error_of("", {"phsics.shear_rate=1e-4"}),
              "--set phsics.shear_rate: unknown section [phsics] (did you mean [physics]?)");
  EXPECT_CONTAINS(error_of("", {"system.n=64.5"}), "--set system.n: must be an integer");
  EXPECT_CONTAINS(error_of("", {"physics.shear_rate=fast"}),
              "--set physics.shear_rate: must be a number (got string \"fast\")");
  EXPECT_CONTAINS(error_of("", {"integrator.dt=-1"}),
              "--set integrator.dt: must be > 0 (got -1)");
  EXPECT_CONTAINS(error_of("", {"physics.contact=hooke"}),
              "--set physics.contact: must be \"harmonic\" or \"hertz\"");
  EXPECT_CONTAINS(error_of("", {"physics.precision=single"}),
              "--set physics.precision: must be \"double\" or \"mixed\" (got \"single\")");
  EXPECT_CONTAINS(error_of("[physics]\nprecision = 32\n"),
              "scene.toml:2: physics.precision: must be \"double\" or \"mixed\"");
  EXPECT_EQ(parse_scene("", "x", {"physics.precision=mixed"}).physics.precision, Precision::Mixed);
  EXPECT_CONTAINS(error_of("", {"output.per_particle=[\"speed\"]"}),
              "--set output.per_particle: unknown name \"speed\"");
  EXPECT_CONTAINS(error_of("", {"integrator.dt"}),
              "--set integrator.dt: expected section.key=value");
  EXPECT_CONTAINS(error_of("", {"dt=0.1"}), "--set dt: expected section.key=value");
  EXPECT_CONTAINS(error_of("", {"system.box.x=1"}), "--set system.box.x: unknown key");
  // A line break cannot smuggle a second key in.
  EXPECT_CONTAINS(error_of("", {"integrator.dt=0.1\nseed = 3"}),
              "--set integrator.dt: must be a number");
  // An override error never carries a line number of the file.
  const std::string msg = error_of("[integrator]\ndt = 0.02\n", {"integrator.dt=0"});
  EXPECT_EQ(msg, "--set integrator.dt: must be > 0 (got 0)");
}

// ------------------------------------------------------- validate() direct ---

TEST(SceneValidate, NamesTheKey) {
  Scene s;
  s.integrator.dt = -0.01;
  EXPECT_CONTAINS(validate_error(s), "integrator.dt: must be > 0 (got -0.01)");

  s = Scene{};
  s.system.box = std::array<double, 2>{10.0, 10.0};  // packing_fraction still set
  EXPECT_CONTAINS(validate_error(s), "system.packing_fraction and system.box");

  s = Scene{};
  s.system.packing_fraction.reset();
  EXPECT_CONTAINS(validate_error(s), "system.packing_fraction");

  s = Scene{};
  s.system.seed = std::numeric_limits<std::uint64_t>::max();
  EXPECT_CONTAINS(validate_error(s), "system.seed");

  s = Scene{};
  s.output.per_particle = {"force", "force"};
  EXPECT_CONTAINS(validate_error(s), "output.per_particle");

  s = Scene{};
  s.run.discard_strain = s.run.strain;
  EXPECT_CONTAINS(validate_error(s), "run.discard_strain: must be < run.strain");

  s = Scene{};
  s.neighbor.skin = std::numeric_limits<double>::quiet_NaN();
  EXPECT_CONTAINS(validate_error(s), "neighbor.skin: must be finite");
}

// ------------------------------------------------------------ load_scene ---

TEST(SceneLoad, MissingFileIsIoError) {
  const std::string path = "/nonexistent-dir-spheroshear/scene.toml";
  try {
    load_scene(path);
    FAIL() << "no IoError";
  } catch (const IoError& e) {
    EXPECT_CONTAINS(std::string(e.what()), path);
  }
}

TEST(SceneLoad, OriginIsThePath) {
  const auto path =
      (std::filesystem::temp_directory_path() / ("unit_scene_" + std::to_string(::getpid()) + ".toml"))
          .string();
  {
    std::ofstream out(path);
    out << "[system]\nn = 32\n[integrator]\ndt = -1\n";
  }
  try {
    load_scene(path);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), path + ":4: integrator.dt: must be > 0 (got -1)");
  }
  const Scene s = load_scene(path, {"integrator.dt=0.01"});
  EXPECT_EQ(s.source, path);
  EXPECT_EQ(s.system.n, 32);
  EXPECT_EQ(s.integrator.dt, 0.01);
  std::filesystem::remove(path);
}

// ----------------------------------------------------------------- sample ---

TEST(SceneSample, ParsesAndRoundTrips) {
  const Scene d = parse_scene("", "x");
  EXPECT_TRUE(d.sample.observables.empty());
  EXPECT_FALSE(d.sample.from_strain.has_value());
  EXPECT_EQ(d.sample.grid, 12);
  EXPECT_EQ(to_toml(d).find("\nfrom_strain = "), std::string::npos);  // unset: not written
  const Scene s = parse_scene(
      "[run]\nstrain = 4.0\n[sample]\nobservables = [\"orientation\", \"nematic_field\"]\n"
      "every_strain = 0.05\nfrom_strain = 1\nbin_width = 0.1\nwindow = 0.25\nstrip_width = 0.5\n"
      "strain_window = 2.0\ngrid = 8\n",
      "x");
  EXPECT_EQ(s.sample.observables, (std::vector<std::string>{"orientation", "nematic_field"}));
  EXPECT_EQ(s.sample.every_strain, 0.05);
  ASSERT_TRUE(s.sample.from_strain.has_value());
  EXPECT_EQ(*s.sample.from_strain, 1.0);
  EXPECT_EQ(s.sample.bin_width, 0.1);
  EXPECT_EQ(s.sample.window, 0.25);
  EXPECT_EQ(s.sample.strip_width, 0.5);
  EXPECT_EQ(s.sample.strain_window, 2.0);
  EXPECT_EQ(s.sample.grid, 8);
  EXPECT_CONTAINS(to_toml(s), "\nfrom_strain = 1.0\n");
  expect_round_trip(s);
  expect_round_trip(parse_scene("[sample]\nobservables = [\"all\"]\n", "x"));
  expect_round_trip(parse_scene("", "x", {"sample.from_strain=0", "sample.grid=1"}));
  Scene odd;
  odd.sample.observables = {"strain_windows", "flow_profile"};
  odd.sample.from_strain = 0.1 + 0.2;
  odd.sample.window = 1.0 / 3.0;
  expect_round_trip(odd);
}

TEST(SceneSample, Errors) {
  struct Case {
    std::string text, expected;
  };
  const std::vector<Case> cases = {
      {"[sample]\nobservables = \"all\"\n", "scene.toml:2: sample.observables: must be an array of strings"},
      {"[sample]\nobservables = [1]\n", "scene.toml:2: sample.observables: entries must be strings"},
      {"[sample]\n\nobservables = [\"orientaton\"]\n",
       "scene.toml:3: sample.observables: unknown observable \"orientaton\" (did you mean \"orientation\"?)"},
      {"[sample]\nobservables = [\"flow_profile\", \"flow_profile\"]\n",
       "scene.toml:2: sample.observables: \"flow_profile\" is given more than once"},
      {"[sample]\nobservables = [\"all\", \"flow_profile\"]\n",
       "scene.toml:2: sample.observables: \"all\" must be the only entry"},
      {"[sample]\nevery_strain = -0.1\n", "scene.toml:2: sample.every_strain: must be >= 0"},
      {"[sample]\nfrom_strain = -1\n", "scene.toml:2: sample.from_strain: must be >= 0"},
      {"[sample]\nfrom_strain = 10\n", "scene.toml:2: sample.from_strain: must be < run.strain"},
      {"[sample]\nfrom_strain = 3\n[run]\nstrain = 3.0\ndiscard_strain = 1\n",
       "scene.toml:2: sample.from_strain: must be < run.strain (got 3, run.strain = 3)"},
      {"[sample]\nbin_width = 0\n", "scene.toml:2: sample.bin_width: must be > 0"},
      {"[sample]\nwindow = -1\n", "scene.toml:2: sample.window: must be > 0"},
      {"[sample]\nstrip_width = 0\n", "scene.toml:2: sample.strip_width: must be > 0"},
      {"[sample]\nstrain_window = nan\n", "scene.toml:2: sample.strain_window: must be finite"},
      {"[sample]\ngrid = 0\n", "scene.toml:2: sample.grid: must be >= 1"},
      {"[sample]\ngrid = 2.5\n", "scene.toml:2: sample.grid: must be an integer"},
      {"[sample]\nbinwidth = 0.1\n", "scene.toml:2: sample.binwidth: unknown key (did you mean sample.bin_width?)"},
      {"[sampel]\ngrid = 3\n", "[sampel]: unknown section (did you mean [sample]?)"},
  };
  for (const auto& c : cases) {
    const std::string msg = error_of(c.text);
    EXPECT_CONTAINS(msg, c.expected) << "scene:\n" << c.text;
  }
  // From the command line.
  EXPECT_CONTAINS(error_of("", {"sample.grid=0"}), "--set sample.grid: must be >= 1");
  // Every observable of the analysis is accepted.
  for (const char* name : {"orientation", "flow_profile", "velocity_correlation", "density_correlation",
                           "nematic_correlation", "angular_velocity_correlation", "correlation_lengths",
                           "nematic_field", "strain_windows", "all"})
    EXPECT_NO_THROW(parse_scene(std::string("[sample]\nobservables = [\"") + name + "\"]\n", "x")) << name;
}

}  // namespace
}  // namespace spheroshear

namespace spheroshear {
namespace {

// Found by tests/fuzz/fuzz_scene: a --set bare word that is not UTF-8 was
// taken as a string, and the resolved scene (RUN_DIR/scene.toml, the copy in
// every checkpoint that resume parses) then failed to parse.
TEST(SceneFuzzRegressions, SetValueMustBeUtf8) {
  for (const std::string bad : {"ab\xff" "cd", "\xc0\xaf", "\xed\xa0\x80", "\xf4\x90\x80\x80", "x\xe2\x82"}) {
    try {
      (void)parse_scene("", "s.toml", {"initial.file=" + bad});
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("--set initial.file"), std::string::npos) << what;
      EXPECT_NE(what.find("UTF-8"), std::string::npos) << what;
    }
  }
  // Valid UTF-8 and control characters still work and round-trip.
  const Scene s = parse_scene("", "s.toml", {"initial.file=d\xc3\xa9j\xc3\xa0/\x01run\xf0\x9f\x99\x82"});
  EXPECT_EQ(s.initial.file, "d\xc3\xa9j\xc3\xa0/\x01run\xf0\x9f\x99\x82");
  expect_same(parse_scene(to_toml(s), "s.toml"), s);
}

// A scene file whose name is not UTF-8 still gives a resolved scene that parses.
TEST(SceneFuzzRegressions, ResolvedSceneOfNonUtf8FileNameParses) {
  const Scene s = parse_scene("[system]\nn = 8\n", "run\xff\xfe.toml");
  const std::string text = to_toml(s);
  EXPECT_NE(text.find("# Source: run??.toml"), std::string::npos) << text;
  EXPECT_NO_THROW((void)parse_scene(text, "resolved.toml"));
}

}  // namespace
}  // namespace spheroshear

// ---------------------------------------------------------------- schema ---
// The declared keys (host/scene/schema.hpp) are the ones the parser, the
// validation and the writer know: each test walks the declaration.

#include "host/scene/schema.hpp"

namespace spheroshear {
namespace {

// --set values under which every key applies: the adaptive method (its step
// bounds) and a lattice start (rows and columns).
const std::vector<std::string> kEveryKeyApplies = {"integrator.method=adaptive", "initial.kind=lattice",
                                                   "system.dispersity=monodisperse"};

std::vector<std::string> with(std::vector<std::string> sets, const std::string& more) {
  sets.push_back(more);
  return sets;
}

TEST(SceneSchema, KeysAreUniqueAndComplete) {
  std::set<std::string_view> dotted;
  for (const SceneKey& k : scene_keys()) {
    EXPECT_TRUE(dotted.insert(k.dotted).second) << k.dotted << " declared twice";
    EXPECT_EQ(std::string(k.section) + "." + std::string(k.name), k.dotted);
    EXPECT_EQ(find_scene_key(k.dotted), &k);
    EXPECT_FALSE(k.meaning.empty()) << k.dotted;
    EXPECT_FALSE(key_type_name(k).empty()) << k.dotted;
    EXPECT_FALSE(key_allowed_doc(k).empty()) << k.dotted;
  }
  EXPECT_EQ(find_scene_key("system.nope"), nullptr);
  EXPECT_EQ(scene_sections(), (std::vector<std::string_view>{"system", "initial", "physics", "integrator",
                                                             "neighbor", "run", "output", "sample"}));
}

// Every declared key is written by to_toml (where it is set and applies), and
// nothing else is: the resolved scenes of two scenes that set every key (one
// with a box, one with a packing fraction) hold exactly the declared keys.
TEST(SceneSchema, ResolvedSceneWritesTheDeclaredKeys) {
  const std::vector<std::string> every = with(with(kEveryKeyApplies, "initial.rows=4"), "sample.from_strain=1");
  const Scene phi = parse_scene("", "x", with(every, "initial.columns=4"));
  const Scene box = parse_scene("", "x", {"system.box=[10, 10]", "sample.from_strain=1"});
  std::set<std::string> written;
  for (const Scene* s : {&phi, &box}) {
    std::istringstream in(to_toml(*s));
    std::string line, section;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      if (line[0] == '[') {
        section = line.substr(1, line.size() - 2);
        continue;
      }
      written.insert(section + "." + line.substr(0, line.find(" = ")));
    }
  }
  std::set<std::string> declared;
  for (const SceneKey& k : scene_keys()) declared.insert(std::string(k.dotted));
  EXPECT_EQ(written, declared);
}

// value_toml() is the resolved scene's spelling, and --set takes it back.
TEST(SceneSchema, EveryKeyReadsBackItsValue) {
  const Scene s = parse_scene("", "x", with(with(with(kEveryKeyApplies, "initial.rows=3"), "initial.columns=5"),
                                            "sample.from_strain=0.5"));
  for (const SceneKey& k : scene_keys()) {
    const std::optional<std::string> v = value_toml(k, s);
    if (k.dotted == "system.box") {
      EXPECT_FALSE(v.has_value());
      continue;
    }
    ASSERT_TRUE(v.has_value()) << k.dotted;
    const Scene back = parse_scene(to_toml(s), "x", {std::string(k.dotted) + "=" + *v});
    EXPECT_EQ(value_toml(k, back), v) << k.dotted;
    EXPECT_EQ(to_toml(back), to_toml(s)) << k.dotted;
  }
  EXPECT_EQ(value_toml(*find_scene_key("integrator.method"), s), "\"adaptive\"");
  EXPECT_EQ(value_toml(*find_scene_key("initial.rows"), s), "3");
  EXPECT_EQ(value_toml(*find_scene_key("physics.shear_rate"), s), "1e-5");
}

// A value outside a key's declared range is refused, naming the key.
TEST(SceneSchema, EveryDeclaredRangeIsChecked) {
  int checked = 0;
  for (const SceneKey& k : scene_keys()) {
    const std::string dotted(k.dotted);
    std::vector<std::string> bad;
    if (k.min) bad.push_back(std::to_string(*k.min - 1));
    if (k.max && *k.max < std::numeric_limits<std::int64_t>::max()) bad.push_back(std::to_string(*k.max + 1));
    const bool pair = key_type_name(k) == "array of 2 floats";
    auto value = [&](double x) {
      const std::string t = shortest(x);
      return pair ? "[" + t + ", 1]" : t;
    };
    if (k.lo) bad.push_back(value(k.lo_open ? *k.lo : *k.lo - 1));
    if (k.hi) bad.push_back(value(k.hi_open ? *k.hi : *k.hi + 1));
    for (const std::string& v : bad) {
      const std::string msg = error_of("", with(kEveryKeyApplies, dotted + "=" + v));
      EXPECT_CONTAINS(msg, "--set " + dotted + ": ") << v;
      EXPECT_CONTAINS(msg, "must be") << v;
      ++checked;
    }
  }
  EXPECT_GT(checked, 25);
}

// A value of another type is refused, naming the key (a table is no key's type).
TEST(SceneSchema, EveryKeyChecksItsType) {
  for (const SceneKey& k : scene_keys()) {
    const std::string text = std::string("[").append(k.section).append("]\n").append(k.name).append(" = { a = 1 }\n");
    const std::string msg = error_of(text);
    EXPECT_CONTAINS(msg, "scene.toml:2: " + std::string(k.dotted) + ": ");
    EXPECT_CONTAINS(msg, "(got a table)");
  }
}

// The enums' names: each enumerator's name parses to it and is written back.
TEST(SceneSchema, EnumNamesRoundTrip) {
  int enums = 0;
  for (const SceneKey& k : scene_keys()) {
    const auto* c = std::get_if<ChoiceField>(&k.field);
    if (!c) continue;
    ++enums;
    EXPECT_GE(c->names.size(), 2u) << k.dotted;
    for (std::size_t i = 0; i < c->names.size(); ++i) {
      Scene s;
      c->set(s, i);
      EXPECT_EQ(c->get(s), i);
      EXPECT_EQ(value_toml(k, s), toml_string(c->names[i])) << k.dotted;
    }
    Scene bad;
    c->set(bad, c->names.size());
    EXPECT_EQ(value_toml(k, bad), "\"invalid\"");
  }
  EXPECT_GE(enums, 5);  // dispersity, kind, contact, precision, method
  EXPECT_EQ(find_scene_key("initial.kind") != nullptr, true);
  EXPECT_EQ(std::get<ChoiceField>(find_scene_key("initial.kind")->field).names.size(), 9u);
  EXPECT_EQ(std::get<ChoiceField>(find_scene_key("physics.contact")->field).names.size(), kAllContactLaws.size());
}

// The built-in scene holds the declared built-in lines and nothing else.
TEST(SceneSchema, BuiltInSceneIsTheDeclaredLines) {
  const std::string text = default_scene_toml();
  int lines = 0;
  for (const SceneKey& k : scene_keys()) {
    if (k.builtin_value.empty()) {
      EXPECT_EQ(text.find(std::string("\n").append(k.name).append(" = ")), std::string::npos) << k.dotted;
      continue;
    }
    ++lines;
    EXPECT_CONTAINS(text, std::string("\n").append(k.name).append(" = ").append(k.builtin_value));
  }
  std::istringstream in(text);
  std::string line;
  int keys = 0;
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#' && line[0] != '[') ++keys;
  EXPECT_EQ(keys, lines);
  EXPECT_CONTAINS(text, "\nn = 512                      # number of spherocylinders");
}

// A key that does not apply is refused with its own message, and left out of
// the resolved scene.
TEST(SceneSchema, InapplicableKeys) {
  EXPECT_EQ(error_of("[integrator]\nmethod = \"euler\"\ndt_max = 0.05\n"),
            "scene.toml:3: integrator.dt_max: applies only to integrator.method = \"adaptive\" (method is \"euler\")");
  EXPECT_EQ(error_of("[initial]\nkind = \"phase_separated\"\nrows = 3\n"),
            "scene.toml:3: initial.rows: is not used by initial.kind = \"phase_separated\"; leave it out");
  const Scene defaults;
  const std::string heun = to_toml(defaults);
  EXPECT_EQ(heun.find("\ntolerance = "), std::string::npos);
  EXPECT_CONTAINS(to_toml(parse_scene("", "x", {"integrator.method=adaptive"})), "\ntolerance = 0.001\n");
}

}  // namespace
}  // namespace spheroshear
