"""Shared set-up of the Python package's tests (ctest label `python`): the
CLI binary to compare with, the source tree's example scenes, and small
versions of them that run in seconds."""
import filecmp
import os
import subprocess

import pytest

SRC = os.environ.get("SPHEROSHEAR_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
BIN = os.environ.get("SPHEROSHEAR_BINARY", os.path.join(SRC, "build", "spheroshear"))

# Rods with online analysis ([sample] observables) and a GSD trajectory with
# per-particle extras: every trigger of the run loop fires.
RODS = os.path.join(SRC, "examples/paper/sec3_bidisperse_a4_phi0.905.toml")
RODS_SET = ["system.n=64", "physics.shear_rate=2e-3", "run.strain=0.6", "run.discard_strain=0.2",
            "run.checkpoint_every_strain=0.2", "output.trajectory_every_strain=0.1",
            "output.timeseries_every_strain=0.02", "sample.every_strain=0.1"]
# Disks, a short run.
DISKS = os.path.join(SRC, "examples/accuracy/disks_phi0.85.toml")
DISKS_SET = ["system.n=64", "run.strain=0.6", "run.discard_strain=0.2", "run.checkpoint_every_strain=0.2"]
# Monodisperse rods: particles are interchangeable (the setter's test permutes them).
MONO = os.path.join(SRC, "examples/paper/sec4_monodisperse_a4_phi0.90.toml")
MONO_SET = ["system.n=64", "physics.shear_rate=2e-3", "run.strain=0.4", "run.discard_strain=0.1"]


def cli(*args, check=True):
    """Runs the CLI; returns the CompletedProcess (stderr as text)."""
    p = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError("spheroshear %s: exit %d\n%s" % (" ".join(map(str, args)), p.returncode, p.stderr))
    return p


def sets(overrides):
    out = []
    for o in overrides:
        out += ["--set", o]
    return out


def scene(ss, path, overrides):
    """The scene of `spheroshear run PATH --set O ...` (the overrides at once,
    as the CLI applies them: one at a time some would be inconsistent)."""
    return ss.Scene.load(path, set=overrides)


def run_files(d):
    """Every file of a run directory but run.json (wall times, command line)."""
    out = []
    for root, _, files in os.walk(d):
        for f in files:
            rel = os.path.relpath(os.path.join(root, f), d)
            if rel != "run.json":
                out.append(rel)
    return sorted(out)


def assert_same_files(a, b, only=None):
    fa, fb = run_files(a), run_files(b)
    if only is None:
        assert fa == fb
        names = fa
    else:
        names = only
    for f in names:
        assert filecmp.cmp(os.path.join(a, f), os.path.join(b, f), shallow=False), "%s differs" % f
    return names


@pytest.fixture(scope="session")
def ss():
    import spheroshear
    return spheroshear
