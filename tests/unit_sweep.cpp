// Sweep files (host/app/sweep.hpp): expansion of the grid, run names, errors
// that name the sweep file's line and key, and a sweep directory that never
// mixes the results of different scenes. The run through Snakemake itself
// is tests/sweep_snakemake.sh (ctest label `sweep`).
#include "host/app/sweep.hpp"

#include <gtest/gtest.h>

#include "cli_support.hpp"
#include "host/base/errors.hpp"
#include "host/scene/scene.hpp"

using namespace spheroshear;
using namespace spheroshear::test;
namespace fs = std::filesystem;

namespace {

const char* kInline = R"(# a small phi x rate x seed grid
[base.system]
n = 64
asphericity = 4.0

[base.run]
strain = 0.5
discard_strain = 0.1

[sweep]
"system.packing_fraction" = [0.80, 0.85]
"physics.shear_rate" = [1e-5, 4e-5]
"system.seed" = [1, 2, 3]
)";

// The message of the InputError that parse_sweep throws for `text`.
std::string error_of(const std::string& text) {
  try {
    parse_sweep(text, "s.toml", ".");
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError for:\n" << text;
  return "";
}

#define EXPECT_HAS(text, part) EXPECT_NE(std::string(text).find(part), std::string::npos) << (text)

}  // namespace

TEST(Sweep, ExpandsTheProductInFileOrderWithReadableNames) {
  const SweepPlan plan = parse_sweep(kInline, "phi_rate.toml", ".");
  ASSERT_EQ(plan.keys, (std::vector<std::string>{"system.packing_fraction", "physics.shear_rate", "system.seed"}));
  ASSERT_EQ(plan.runs.size(), 12u);
  EXPECT_EQ(plan.runs[0].name, "packing_fraction=0.8,shear_rate=1e-05,seed=1");
  EXPECT_EQ(plan.runs[1].name, "packing_fraction=0.8,shear_rate=1e-05,seed=2");
  EXPECT_EQ(plan.runs[3].name, "packing_fraction=0.8,shear_rate=4e-05,seed=1");
  EXPECT_EQ(plan.runs[11].name, "packing_fraction=0.85,shear_rate=4e-05,seed=3");
  // Each resolved scene holds the base and its grid point, and reads back.
  const Scene s = parse_scene(plan.runs[11].scene_toml, "resolved");
  EXPECT_EQ(s.system.n, 64);
  EXPECT_DOUBLE_EQ(*s.system.packing_fraction, 0.85);
  EXPECT_DOUBLE_EQ(s.physics.shear_rate, 4e-5);
  EXPECT_EQ(s.system.seed, 3u);
  EXPECT_DOUBLE_EQ(s.run.strain, 0.5);
  EXPECT_DOUBLE_EQ(s.run.discard_strain, 0.1);
  // The scene names the path the Snakefile runs it from.
  EXPECT_HAS(plan.runs[0].scene_toml, "# Source: runs/packing_fraction=0.8,shear_rate=1e-05,seed=1/scene.toml");
  EXPECT_EQ(plan.runs[0].params[2].json_value, "1");
  EXPECT_EQ(plan.runs[0].params[1].json_value, "1e-05");
}

TEST(Sweep, NestedAndQuotedKeysAreTheSameAndKeepFileOrder) {
  const std::string nested = R"([base.system]
n = 32
[sweep]
physics.shear_rate = [0.01]
[sweep.system]
seed = [5, 6]
)";
  const SweepPlan plan = parse_sweep(nested, "n.toml", ".");
  ASSERT_EQ(plan.keys, (std::vector<std::string>{"physics.shear_rate", "system.seed"}));
  ASSERT_EQ(plan.runs.size(), 2u);
  EXPECT_EQ(plan.runs[1].name, "shear_rate=0.01,seed=6");
}

TEST(Sweep, BaseFileIsRelativeToTheSweepFile) {
  const fs::path d = fresh_dir("sweep_base");
  fs::create_directories(d / "cfg");
  write_file(d / "cfg" / "scene.toml", "[system]\nn = 48\npacking_fraction = 0.7\n[physics]\ncontact = \"hertz\"\n");
  write_file(d / "cfg" / "sw.toml", "base = \"scene.toml\"\n[sweep]\n\"physics.contact\" = [\"harmonic\", \"hertz\"]\n"
                                    "\"system.box\" = [[20, 20], [30.5, 30.5]]\n");
  const SweepPlan plan = load_sweep((d / "cfg" / "sw.toml").string());
  EXPECT_EQ(plan.base, (d / "cfg" / "scene.toml").string());
  ASSERT_EQ(plan.runs.size(), 4u);
  EXPECT_EQ(plan.runs[0].name, "contact=harmonic,box=20x20");
  EXPECT_EQ(plan.runs[3].name, "contact=hertz,box=30.5x30.5");
  const Scene s = parse_scene(plan.runs[0].scene_toml, "resolved");
  EXPECT_EQ(s.system.n, 48);
  EXPECT_EQ(s.physics.contact, ContactLaw::Harmonic);
  ASSERT_TRUE(s.system.box.has_value());  // the swept box replaces the base's packing fraction
  EXPECT_FALSE(s.system.packing_fraction.has_value());
  // A base file that is not there names the sweep file's line.
  write_file(d / "cfg" / "missing.toml", "\nbase = \"nope.toml\"\n[sweep]\n\"system.seed\" = [1]\n");
  try {
    load_sweep((d / "cfg" / "missing.toml").string());
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_HAS(e.what(), "missing.toml:2: base: cannot read scene file");
    EXPECT_HAS(e.what(), "nope.toml");
  }
  // An error inside the base file names that file and its line.
  write_file(d / "cfg" / "scene.toml", "[system]\nn = 48\n[integrator]\ndt = -1.0\n");
  try {
    load_sweep((d / "cfg" / "sw.toml").string());
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_HAS(e.what(), "scene.toml:4: integrator.dt: must be > 0");
  }
}

TEST(Sweep, NamesAreSanitized) {
  EXPECT_EQ(sanitize_label("a/b c"), "a_b_c");
  EXPECT_EQ(sanitize_label(".hidden"), "_hidden");
  EXPECT_EQ(sanitize_label(""), "_");
  EXPECT_EQ(sanitize_label("1e-05"), "1e-05");
  EXPECT_EQ(sanitize_label("x=1,y"), "x_1_y");
  const SweepPlan plan = parse_sweep("[base.system]\nn = 32\n[sweep]\n\"initial.file\" = [\"../a b/c.gsd\"]\n", "s.toml", ".");
  EXPECT_EQ(plan.runs[0].name, "file=_._a_b_c.gsd");
  // Keys that share their last component are named in full.
  std::vector<SweepParam> ps(2);
  ps[0].key = "a.strain";
  ps[0].label = "1";
  ps[1].key = "b.strain";
  ps[1].label = "2";
  EXPECT_EQ(run_name({"a.strain", "b.strain"}, ps), "a.strain=1,b.strain=2");
}

TEST(Sweep, ErrorsNameTheFileLineAndKey) {
  // A bad value in a multi-line array: the line of that value.
  EXPECT_HAS(error_of("[sweep]\n\"physics.shear_rate\" = [\n  1e-5,\n  -1.0,\n]\n"),
             "s.toml:4: sweep \"physics.shear_rate\" = -1.0: must be >= 0");
  // An unknown key, with the engine's suggestion.
  EXPECT_HAS(error_of("[sweep]\n\n\"physics.shear_rat\" = [1e-5]\n"), "s.toml:3: sweep \"physics.shear_rat\"");
  EXPECT_HAS(error_of("[sweep]\n\n\"physics.shear_rat\" = [1e-5]\n"), "did you mean physics.shear_rate?");
  // A string key's accepted values.
  EXPECT_HAS(error_of("[sweep]\n\"physics.contact\" = [\"harmonic\", \"hertzz\"]\n"), "s.toml:2:");
  EXPECT_HAS(error_of("[sweep]\n\"physics.contact\" = [\"harmonic\", \"hertzz\"]\n"), "\"hertz\"");
  // Inline base keys: their own line.
  EXPECT_HAS(error_of("[base.system]\nn = 32\n[base.integrator]\ndt = -0.01\n[sweep]\n\"system.seed\" = [1]\n"),
             "s.toml:4: base.integrator.dt: must be > 0");
  EXPECT_HAS(error_of("[base.system]\nn = 32\n[base.physics]\nshear_rat = 1\n[sweep]\n\"system.seed\" = [1]\n"),
             "s.toml:4: base.physics.shear_rat: unknown key (did you mean physics.shear_rate?)");
  EXPECT_HAS(error_of("[base.system]\nn = 33\n[sweep]\n\"system.seed\" = [1]\n"), "s.toml:2: base.system.n: must be even");
  EXPECT_HAS(error_of("[base.system]\nn = 32.0\n[sweep]\n\"system.seed\" = [1]\n"), "s.toml:2: base.system.n: must be an integer");
  EXPECT_HAS(error_of("[base.system]\npacking_fraction = 0.5\nbox = [10, 10]\n[sweep]\n\"system.seed\" = [1]\n"),
             "s.toml:3: base.system.box: cannot be given together with base.system.packing_fraction (line 2)");
  // A combination: the run is named.
  EXPECT_HAS(error_of("[base.run]\nstrain = 1.0\n[sweep]\n\"system.seed\" = [1]\n\"run.discard_strain\" = [0.5, 2.0]\n"),
             "s.toml:5: sweep \"run.discard_strain\" = 2.0: must be < run.strain (got 2, run.strain = 1) (run seed=1,discard_strain=2)");
  // The shape of the sweep file.
  EXPECT_HAS(error_of("[sweep]\n\"system.seed\" = 3\n"), "s.toml:2: sweep \"system.seed\": must be an array");
  EXPECT_HAS(error_of("[sweep]\n\"system.seed\" = []\n"), "s.toml:2: sweep \"system.seed\": must list at least one value");
  EXPECT_HAS(error_of("[sweep]\n\"system.seed\" = [1,\n 2,\n 1]\n"), "s.toml:4: sweep \"system.seed\": 1 gives the run-name value \"1\" already given on line 2");
  EXPECT_HAS(error_of("[base.system]\nn = 32\n"), "s.toml: [sweep]: missing");
  EXPECT_HAS(error_of("[sweep]\n"), "s.toml:1: [sweep]: no keys");
  EXPECT_HAS(error_of("base = 3\n[sweep]\n\"system.seed\" = [1]\n"), "s.toml:1: base: must be a scene file name");
  EXPECT_HAS(error_of("[sweep]\n\"system.seed\" = [1]\n[runs]\nx = 1\n"), "s.toml:3: runs: unknown key");
  EXPECT_HAS(error_of("[sweep]\n\"system.seed\" = [1\n"), "s.toml:2: TOML syntax error");
  EXPECT_HAS(error_of("[sweep]\n\"system.packing_fraction\" = [0.5]\n\"system.box\" = [[10, 10]]\n"),
             "s.toml:3: sweep \"system.box\": cannot be swept together with system.packing_fraction (line 2)");
  EXPECT_HAS(error_of("[sweep]\n\"seed\" = [1]\n"),
             "s.toml:2: sweep \"seed\" = 1: expected section.key=value (did you mean system.seed?)");
}

TEST(Sweep, DirectoryIsWrittenOnceAndNeverMixesScenes) {
  const fs::path d = fresh_dir("sweep_dir");
  const SweepPlan plan = parse_sweep(kInline, "phi_rate.toml", ".");
  const SweepPrepared a = prepare_sweep_dir(plan, d.string(), "/bin/spheroshear", "/src/scripts");
  EXPECT_EQ(a.created, 12);
  EXPECT_EQ(a.unchanged, 0);
  const fs::path first = d / "runs" / plan.runs[0].name / "scene.toml";
  ASSERT_TRUE(fs::exists(first));
  EXPECT_EQ(slurp(first), plan.runs[0].scene_toml);
  const auto cfg = read_json(d / "sweep.json");
  EXPECT_EQ(cfg["spheroshear"], "/bin/spheroshear");
  EXPECT_EQ(cfg["runs"].size(), 12u);
  EXPECT_EQ(cfg["runs"][11]["params"]["system.seed"], 3);
  EXPECT_DOUBLE_EQ(cfg["runs"][11]["params"]["physics.shear_rate"].get<double>(), 4e-5);

  // The run rewrites scene.toml with its own header: still the same scene.
  const auto mtime = fs::last_write_time(first);
  write_file(first, "# another header\n" + plan.runs[0].scene_toml);
  const auto again_time = fs::last_write_time(first);
  const SweepPrepared b = prepare_sweep_dir(plan, d.string(), "/bin/spheroshear", "/src/scripts");
  EXPECT_EQ(b.created, 0);
  EXPECT_EQ(b.unchanged, 12);
  EXPECT_EQ(fs::last_write_time(first), again_time) << "an identical scene is left alone";
  (void)mtime;

  // A changed base (a lower total strain would drop results): every run
  // differs; nothing is written, not even the runs that would be new (seed 4).
  std::string changed = kInline;
  changed.replace(changed.find("strain = 0.5"), 12, "strain = 0.4");
  changed.replace(changed.find("[1, 2, 3]"), 9, "[1, 2, 3, 4]");
  const SweepPlan plan2 = parse_sweep(changed, "phi_rate.toml", ".");
  try {
    prepare_sweep_dir(plan2, d.string(), "/bin/spheroshear", "/src/scripts");
    ADD_FAILURE() << "a different scene was accepted";
  } catch (const InputError& e) {
    EXPECT_HAS(e.what(), "hold a different scene");
    EXPECT_HAS(e.what(), "refusing to mix results");
    EXPECT_HAS(e.what(), "packing_fraction=0.8,shear_rate=1e-05,seed=1/scene.toml: line");
    EXPECT_HAS(e.what(), "`strain = 0.5` there, `strain = 0.4` in the sweep");
  }
  ASSERT_EQ(plan2.runs[3].name, "packing_fraction=0.8,shear_rate=1e-05,seed=4");
  EXPECT_FALSE(fs::exists(d / "runs" / plan2.runs[3].name)) << "nothing is written when a run differs";

  // A run directory with results but no scene.toml is not taken over either.
  fs::remove(d / "runs" / plan.runs[5].name / "scene.toml");
  write_file(d / "runs" / plan.runs[5].name / "timeseries.csv", "step\n");
  EXPECT_THROW(prepare_sweep_dir(plan, d.string(), "/bin/spheroshear", "/src/scripts"), InputError);

  // Directories of other sweeps are reported, not touched.
  fs::remove_all(d / "runs" / plan.runs[5].name);
  fs::create_directories(d / "runs" / "old-run");
  const SweepPrepared c = prepare_sweep_dir(plan, d.string(), "/bin/spheroshear", "/src/scripts");
  EXPECT_EQ(c.created, 1);
  EXPECT_EQ(c.foreign, std::vector<std::string>{"old-run"});
}

// Raising run.strain, and nothing else, extends the runs: their scene.toml
// is rewritten (newer than a finished run's summary.json, so Snakemake
// reruns it) and sweep.json gives the run rule the strain to resume to.
TEST(Sweep, LargerStrainExtendsTheRunsAndNothingElseDoes) {
  const fs::path d = fresh_dir("sweep_extend");
  const SweepPlan plan = parse_sweep(kInline, "phi_rate.toml", ".");
  prepare_sweep_dir(plan, d.string(), "/bin/spheroshear", "/src/scripts");
  EXPECT_DOUBLE_EQ(read_json(d / "sweep.json")["runs"][0]["strain"].get<double>(), 0.5);
  std::string longer = kInline;
  longer.replace(longer.find("strain = 0.5"), 12, "strain = 2.0");
  const SweepPlan plan2 = parse_sweep(longer, "phi_rate.toml", ".");
  const SweepPrepared b = prepare_sweep_dir(plan2, d.string(), "/bin/spheroshear", "/src/scripts");
  EXPECT_EQ(b.extended, 12);
  EXPECT_EQ(b.unchanged, 0);
  EXPECT_EQ(slurp(d / "runs" / plan.runs[0].name / "scene.toml"), plan2.runs[0].scene_toml);
  EXPECT_DOUBLE_EQ(read_json(d / "sweep.json")["runs"][0]["strain"].get<double>(), 2.0);
  // Asked again: nothing more to extend.
  EXPECT_EQ(prepare_sweep_dir(plan2, d.string(), "/bin/spheroshear", "/src/scripts").unchanged, 12);
  // A larger strain together with another change is a different scene.
  std::string both = longer;
  both.replace(both.find("discard_strain = 0.1"), 20, "discard_strain = 0.2");
  both.replace(both.find("strain = 2.0"), 12, "strain = 3.0");
  EXPECT_THROW(prepare_sweep_dir(parse_sweep(both, "phi_rate.toml", "."), d.string(), "/bin/spheroshear",
                                 "/src/scripts"),
               InputError);
  fs::remove_all(d);
}

TEST(Sweep, SameSceneTextIgnoresCommentsOnly) {
  std::string diff;
  EXPECT_TRUE(same_scene_text("# a\n[system]\nn = 1\n", "# b\n\n[system]\nn = 1  \n", &diff));
  EXPECT_FALSE(same_scene_text("[system]\nn = 1\n", "[system]\nn = 2\n", &diff));
  EXPECT_EQ(diff, "line 2: `n = 1` there, `n = 2` in the sweep");
  EXPECT_FALSE(same_scene_text("[system]\n", "[system]\nn = 2\n", &diff));
  EXPECT_HAS(diff, "(end of file) there");
}

TEST(Sweep, CommandLineBadSweepFileIsInputError) {
  const fs::path d = fresh_dir("sweep_cli");
  write_file(d / "bad.toml", "[base.system]\nn = 32\n[sweep]\n\"integrator.dt\" = [0.01, 0.0]\n");
  const Result r = run_cli("sweep bad.toml --out out", d);
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_HAS(r.output, "bad.toml:4: sweep \"integrator.dt\" = 0.0: must be > 0");
  EXPECT_FALSE(fs::exists(d / "out")) << "nothing is written for a bad sweep file";
  EXPECT_EQ(run_cli("sweep missing.toml", d).code, 2);
  const Result h = run_cli("sweep --help", d);
  EXPECT_EQ(h.code, 0);
  EXPECT_HAS(h.output, "--profile");
}

TEST(Sweep, FailedRunsComeFromTheLastAttemptInEachLog) {
  const fs::path d = fresh_dir("sweep_failed_runs");
  const SweepPlan plan = parse_sweep("[base.system]\nn = 32\n[sweep]\n\"system.seed\" = [1, 2, 3, 4, 5]\n", "s.toml", ".");
  ASSERT_EQ(plan.runs.size(), 5u);
  fs::create_directories(d / "logs");
  for (const SweepRun& r : plan.runs) fs::create_directories(d / "runs" / r.name);
  const auto log = [&](int i, const std::string& text) { write_file(d / "logs" / (plan.runs[i].name + ".log"), text); };
  // 0: bad input, the message kept; 1: failed once, then finished (summary.json);
  // 2: interrupted, then failed numerically: the last attempt counts;
  // 3: still running (no exit line); 4: failed, then succeeded without summary.json yet.
  log(0, "== T run runs/seed=1 (Slurm job 7)\nspheroshear: error: system.n: box too small\n== T exit 2\n");
  log(1, "== T run runs/seed=2\nspheroshear: error: x\n== T exit 2\n== T run runs/seed=2\n== T exit 0\n");
  write_file(d / "runs" / plan.runs[1].name / "summary.json", "{}");
  log(2, "== T run r\nspheroshear: warning: slow\n== T exit 130\n== T resume r\nspheroshear: numerical failure: NaN at step 9\n"
         "== T exit 3\n");
  log(3, "== T run r\nspheroshear: error: old\n== T exit 2\n== T resume r\n");
  log(4, "== T run r\nspheroshear: error: old\n== T exit 4\n== T resume r\n== T exit 0\n");
  const std::vector<FailedRun> f = failed_runs(plan, d.string());
  ASSERT_EQ(f.size(), 2u);
  EXPECT_EQ(f[0].name, plan.runs[0].name);
  EXPECT_EQ(f[0].exit_code, 2);
  EXPECT_EQ(f[0].message, "error: system.n: box too small");
  EXPECT_EQ(f[0].log, (d / "logs" / (plan.runs[0].name + ".log")).string());
  EXPECT_EQ(f[1].name, plan.runs[2].name);
  EXPECT_EQ(f[1].exit_code, 3);
  EXPECT_EQ(f[1].message, "numerical failure: NaN at step 9");
  fs::remove_all(d);
}
