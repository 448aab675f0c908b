#!/usr/bin/python3
"""What accuracy costs in time (docs/accuracy.md): `spheroshear accuracy SCENE --out DIR`.

For one scene, runs a grid of integrator settings with the spheroshear binary
and measures, against reference runs at a small dt (double precision):

  * short-time trajectory error: from the same steady-state start, the RMS and
    the largest particle displacement error (positions, and angles times the
    particle's outer extent A + R) after --traj-strain;
  * steady-state bias of pressure, S2, theta2, omega_over_rate and Z: the
    difference of the summary.json means from the reference run's, and that
    difference over the combined block-averaging error (z);
  * cost: wall time per unit strain and integrator force evaluations per unit
    strain (run.json; the second is free of timing noise).

The Verlet skin is a cost-only knob: extra Heun runs at other skins must give
the same trajectory (their error is measured against the default-skin run).
The contact kernel's precision is a grid dimension too: --precisions
double,mixed runs every setting also with physics.precision = "mixed" (the
pair geometry and contact law in float), labelled "_mixed"; the references
are always double. A mixed run's trajectory is also compared with the double
run of the same setting (precision_change_err_rms, _max: the pure effect of
float contacts over --traj-strain).

Writes DIR/accuracy.csv, DIR/accuracy.json (the settings) and, with
scripts/plot_accuracy.py, DIR/accuracy.png. Every run lives in DIR/runs/.
"""
import argparse
import csv
import json
import math
import os
import struct
import subprocess
import sys
import time

OBSERVABLES = ["pressure", "S2", "theta2", "omega_over_rate", "Z"]


def read_checkpoint(path):
    """The named sections of a spheroshear checkpoint (host/io/checkpoint.cpp)."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != b"SPHSHCK1":
        raise ValueError(path + ": not a spheroshear checkpoint")
    off, end = 12, len(data) - 4
    out = {}
    sizes = {1: 1, 2: 4, 3: 8, 4: 8}
    fmts = {2: "<%di", 3: "<%dq", 4: "<%dd"}
    while off < end:
        (n,) = struct.unpack_from("<I", data, off)
        name = data[off + 4:off + 4 + n].decode()
        off += 4 + n
        typ, count = struct.unpack_from("<IQ", data, off)
        off += 12
        size = sizes[typ] * count
        if typ == 1:
            out[name] = data[off:off + size]
        else:
            out[name] = list(struct.unpack_from(fmts[typ] % count, data, off))
        off += size
    return out


def state_error(a, b):
    """RMS and max over particles of the displacement error between two final
    states of the same box and strain (minimum image, Lees-Edwards aware)."""
    lx, ly, g = a["lx"][0], a["ly"][0], a["strain_offset"][0]
    errs = []
    for i in range(len(a["x"])):
        dx = a["x"][i] - b["x"][i]
        dy = a["y"][i] - b["y"][i]
        k = round(dy / ly)
        dy -= k * ly
        dx -= k * g * ly
        dx -= lx * round(dx / lx)
        dth = a["theta"][i] - b["theta"][i]
        dth -= 2 * math.pi * round(dth / (2 * math.pi))
        ext = a["radius"][i] + a["half_length"][i]
        errs.append(math.sqrt(dx * dx + dy * dy + (ext * dth) ** 2))
    rms = math.sqrt(sum(e * e for e in errs) / len(errs)) if errs else 0.0
    return rms, max(errs) if errs else 0.0


class Study:
    def __init__(self, args):
        self.a = args
        self.out = os.path.abspath(args.out)
        os.makedirs(os.path.join(self.out, "runs"), exist_ok=True)
        self.log = open(os.path.join(self.out, "study.log"), "a")

    def say(self, msg):
        line = time.strftime("%H:%M:%S ") + msg
        print(line, file=sys.stderr, flush=True)
        print(line, file=self.log, flush=True)

    def run(self, name, sets):
        """One spheroshear run (reused when already complete)."""
        d = os.path.join(self.out, "runs", name)
        done = os.path.join(d, "run.json")
        if os.path.exists(done) and not self.a.rerun:
            j = json.load(open(done))
            if j.get("status") == "done":
                return d, j
        cmd = [self.a.binary, "run", os.path.abspath(self.a.scene), "--out", d, "--quiet", "--force",
               "--threads", str(self.a.threads)]
        for s in self.a.set + sets:
            cmd += ["--set", s]
        self.say("run " + name)
        p = subprocess.run(cmd, capture_output=True, text=True)
        j = {}
        if os.path.exists(done):
            j = json.load(open(done))
        j["exit_code"] = p.returncode
        if p.returncode != 0:
            j["status"] = "failed"
            j["message"] = (p.stderr or p.stdout).strip().splitlines()[-1:] or [""]
            self.say("  exit %d: %s" % (p.returncode, j["message"][0]))
        return d, j

    def integrator_sets(self, method, dt, tol, skin, precision="double"):
        s = ["integrator.method=%s" % method, "integrator.dt=%r" % dt, "neighbor.skin=%r" % skin,
             "physics.precision=%s" % precision]
        if method == "adaptive":
            s += ["integrator.tolerance=%r" % tol, "integrator.dt_min=%r" % self.a.dt_min,
                  "integrator.dt_max=%r" % self.a.dt_max]
        return s

    def main(self):
        a = self.a
        # 1. A steady-state start for every setting: the scene's start sheared
        # by --warmup-strain with the paper's Heun dt = 0.02. A strain of a
        # whole number of Lx/Ly puts the Lees-Edwards offset back at ~0, which
        # a start from a file assumes.
        warm_dir, warm = self.run("warmup", ["integrator.method=heun", "integrator.dt=0.02",
                                             "run.strain=%r" % a.warmup_strain, "run.discard_strain=0",
                                             "run.checkpoint_every_strain=%r" % a.warmup_strain,
                                             "output.timeseries_every_strain=%r" % (a.warmup_strain / 10),
                                             "output.trajectory_every_strain=0"])
        if warm.get("status") != "done":
            raise SystemExit("warm-up run failed: %s" % warm)
        start = ["initial.kind=file", "initial.file=%s" % os.path.join(warm_dir, "checkpoint.bin")]
        traj = start + ["run.strain=%r" % a.traj_strain, "run.discard_strain=0",
                        "run.checkpoint_every_strain=%r" % a.traj_strain,
                        "output.timeseries_every_strain=%r" % a.traj_strain, "output.trajectory_every_strain=0"]
        steady = start + ["run.strain=%r" % a.steady_strain, "run.discard_strain=%r" % a.discard_strain,
                          "run.checkpoint_every_strain=%r" % a.steady_strain,
                          "output.timeseries_every_strain=%r" % a.sample_strain,
                          "output.trajectory_every_strain=0"]

        settings = []
        for prec in a.precisions:
            for m in a.methods:
                for dt in a.dts:
                    settings.append((m, dt, None, a.skin, prec))
            for tol in a.tols:
                settings.append(("adaptive", 0.02, tol, a.skin, prec))
            for skin in a.skins:
                settings.append(("heun", 0.02, None, skin, prec))

        # 2. References: Heun at a small dt.
        ref_traj_dir, ref_traj = self.run("ref_traj", traj + self.integrator_sets("heun", a.ref_dt, None, a.skin))
        ref_state = read_checkpoint(os.path.join(ref_traj_dir, "checkpoint.bin"))
        ref_ss_dir, ref_ss = self.run("ref_steady",
                                      steady + self.integrator_sets("heun", a.steady_ref_dt, None, a.skin))
        ref_sum = json.load(open(os.path.join(ref_ss_dir, "summary.json")))["observables"]

        rows = []
        heun_default = None

        def row_of(label, method, dt, tol, skin, tdir, tj, sdir, sj, precision="double"):
            r = {"scene": a.name, "method": method, "dt": dt, "tolerance": tol if tol is not None else "",
                 "skin": skin, "precision": precision, "label": label,
                 "status": "done" if tj.get("status") == "done" and sj.get("status") == "done" else "failed"}
            if tj.get("status") == "done":
                st = read_checkpoint(os.path.join(tdir, "checkpoint.bin"))
                # A fixed dt that does not divide the trajectory's time ends at
                # a rounded step count, i.e. another strain: no error then.
                r["traj_end_strain"] = st["strain_total"][0]
                if abs(st["strain_total"][0] - ref_state["strain_total"][0]) <= 1e-9 * a.traj_strain:
                    r["traj_err_rms"], r["traj_err_max"] = state_error(st, ref_state)
                r["traj_fevals_per_strain"] = tj["force_evaluations"] / a.traj_strain
                r["traj_wall_per_strain"] = tj["wall_time_s"] / a.traj_strain
            if sj.get("status") == "done":
                r["fevals_per_strain"] = sj["force_evaluations"] / a.steady_strain
                r["wall_per_strain"] = sj["wall_time_s"] / a.steady_strain
                r["rejected"] = sj.get("adaptive_rejected", "")
                r["mean_dt"] = sj.get("adaptive_mean_dt", dt)
                obs = json.load(open(os.path.join(sdir, "summary.json")))["observables"]
                zmax = 0.0
                for o in OBSERVABLES:
                    m, e = obs.get(o, {}).get("mean"), obs.get(o, {}).get("error")
                    mr, er = ref_sum.get(o, {}).get("mean"), ref_sum.get(o, {}).get("error")
                    if None in (m, e, mr, er):
                        continue
                    r[o] = m
                    r[o + "_err"] = e
                    r[o + "_bias"] = m - mr
                    z = (m - mr) / math.sqrt(e * e + er * er) if e > 0 or er > 0 else 0.0
                    r[o + "_z"] = z
                    zmax = max(zmax, abs(z))
                r["bias_zmax"] = zmax
            return r

        double_traj = {}  # label without precision -> final state of the double run
        for (m, dt, tol, skin, prec) in settings:
            base = "%s_dt%g" % (m, dt) if m != "adaptive" else "adaptive_tol%g" % tol
            if skin != a.skin:
                base += "_skin%g" % skin
            label = base if prec == "double" else base + "_" + prec
            isets = self.integrator_sets(m, dt, tol, skin, prec)
            tdir, tj = self.run("traj_" + label, traj + isets)
            sdir, sj = self.run("steady_" + label, steady + isets)
            r = row_of(label, m, dt, tol, skin, tdir, tj, sdir, sj, prec)
            st = read_checkpoint(os.path.join(tdir, "checkpoint.bin")) if tj.get("status") == "done" else None
            if prec == "double" and st is not None:
                double_traj[base] = st
            if prec != "double" and st is not None and base in double_traj:
                r["precision_change_err_rms"], r["precision_change_err_max"] = state_error(st, double_traj[base])
            if m == "heun" and dt == 0.02 and skin == a.skin and prec == "double" and st is not None:
                heun_default = st
            if skin != a.skin and prec == "double" and heun_default is not None and st is not None:
                r["skin_change_err_max"] = state_error(st, heun_default)[1]
            rows.append(r)
        for name, d, j, dt in (("reference_heun_dt%g" % a.steady_ref_dt, ref_ss_dir, ref_ss, a.steady_ref_dt),):
            r = row_of(name, "heun", dt, None, a.skin, ref_traj_dir, ref_traj, d, j)
            r["label"] = name + " (steady reference)"
            rows.append(r)

        cols = ["scene", "label", "method", "dt", "tolerance", "skin", "precision", "status", "traj_err_rms",
                "traj_err_max", "traj_fevals_per_strain", "traj_wall_per_strain", "fevals_per_strain",
                "wall_per_strain", "rejected", "mean_dt", "bias_zmax", "skin_change_err_max", "traj_end_strain",
                "precision_change_err_rms", "precision_change_err_max"]
        for o in OBSERVABLES:
            cols += [o, o + "_err", o + "_bias", o + "_z"]
        path = os.path.join(self.out, "accuracy.csv")
        with open(path, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow(r)
        json.dump({"scene": a.scene, "name": a.name, "set": a.set, "threads": a.threads,
                   "warmup_strain": a.warmup_strain, "traj_strain": a.traj_strain,
                   "steady_strain": a.steady_strain, "discard_strain": a.discard_strain,
                   "sample_strain": a.sample_strain, "ref_dt": a.ref_dt, "steady_ref_dt": a.steady_ref_dt,
                   "dts": a.dts, "tols": a.tols, "skins": a.skins, "dt_min": a.dt_min, "dt_max": a.dt_max,
                   "methods": a.methods, "precisions": a.precisions,
                   "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())},
                  open(os.path.join(self.out, "accuracy.json"), "w"), indent=2)
        self.say("wrote " + path)
        if not a.no_plot:
            here = os.path.dirname(os.path.abspath(__file__))
            subprocess.run([sys.executable, os.path.join(here, "plot_accuracy.py"), path,
                            "--out", os.path.join(self.out, "accuracy.png")])


def floats(s):
    return [float(v) for v in s.split(",") if v]


def names(allowed):
    def parse(s):
        v = [x for x in s.split(",") if x]
        bad = [x for x in v if x not in allowed]
        if bad:
            raise argparse.ArgumentTypeError("unknown %s (allowed: %s)" % (", ".join(bad), ", ".join(allowed)))
        return v
    return parse


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--out", default=None, help="study directory (default accuracy-<scene name>)")
    p.add_argument("--binary", required=True, help="spheroshear binary (the subcommand passes itself)")
    p.add_argument("--name", default=None, help="scene label in the table (default: the file stem)")
    p.add_argument("--set", action="append", default=[], help="scene override for every run (repeatable)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--warmup-strain", type=float, default=1.0)
    p.add_argument("--traj-strain", type=float, default=0.02)
    p.add_argument("--steady-strain", type=float, default=3.0)
    p.add_argument("--discard-strain", type=float, default=0.5)
    p.add_argument("--sample-strain", type=float, default=0.01)
    p.add_argument("--dts", type=floats, default=floats("0.005,0.01,0.02,0.05,0.1,0.15"),
                   help="fixed steps of euler and heun (comma separated)")
    p.add_argument("--tols", type=floats, default=floats("1e-3,3e-3,1e-2,3e-2"),
                   help="adaptive tolerances (comma separated)")
    p.add_argument("--skins", type=floats, default=floats("0.15,0.6"),
                   help="extra Verlet skins for Heun dt = 0.02 (cost only)")
    p.add_argument("--skin", type=float, default=0.3, help="skin of all other runs")
    p.add_argument("--methods", type=names(("euler", "heun")), default=["euler", "heun"],
                   help="fixed-step methods of the dt grid (comma-separated)")
    p.add_argument("--precisions", type=names(("double", "mixed")), default=["double"],
                   help="physics.precision of every setting (comma-separated; references stay double)")
    p.add_argument("--ref-dt", type=float, default=0.001, help="Heun dt of the trajectory reference")
    p.add_argument("--steady-ref-dt", type=float, default=0.005, help="Heun dt of the steady-state reference")
    p.add_argument("--dt-min", type=float, default=1e-5)
    p.add_argument("--dt-max", type=float, default=0.2)
    p.add_argument("--rerun", action="store_true", help="rerun settings whose run directory is complete")
    p.add_argument("--no-plot", action="store_true")
    a = p.parse_args()
    a.name = a.name or os.path.splitext(os.path.basename(a.scene))[0]
    a.out = a.out or "accuracy-" + a.name
    Study(a).main()


if __name__ == "__main__":
    main()
