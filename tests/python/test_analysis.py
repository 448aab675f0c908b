"""ss.analyze / ss.read_analysis: the analyze command's tables as arrays."""
import csv
import math
import os
import shutil

import numpy as np
import pytest

from conftest import RODS, RODS_SET, assert_same_files, cli, scene


@pytest.fixture(scope="module")
def rundir(ss, tmp_path_factory):
    d = tmp_path_factory.mktemp("analysis") / "run"
    ss.Simulation(scene(ss, RODS, RODS_SET), threads=1).run(out=d, progress=False)
    return d


def test_arrays_are_the_csvs(ss, rundir):
    a = ss.read_analysis(rundir)
    files = sorted(f[:-4] for f in os.listdir(rundir / "analysis") if f.endswith(".csv"))
    assert sorted(a.tables) == files and "density_correlation_cuts" in files
    for name in files:
        with open(rundir / "analysis" / (name + ".csv"), newline="") as f:
            rows = list(csv.reader(f))
        t = a[name]
        assert t.columns == rows[0] and len(t) == len(rows) - 1
        for j, col in enumerate(rows[0]):
            arr = t[col]
            assert not arr.flags.writeable
            for i, r in enumerate(rows[1:]):
                if arr.dtype == np.float64:
                    v = float(r[j])
                    assert arr[i] == v or (math.isnan(v) and math.isnan(arr[i])), (name, col, i)
                else:
                    assert arr[i] == r[j], (name, col, i)
    assert a.summary and isinstance(a.summary, dict)


def test_names(ss, rundir):
    a = ss.read_analysis(rundir)
    assert a.C_n is a.density_correlation_cuts
    assert a.C_S2 is a.nematic_correlation
    x = a.C_n.where(axis="x")
    assert len(x) > 0 and set(x.axis) == {"x"}
    assert x.C_n.dtype == np.float64 and x.axis.dtype.kind == "U"
    with pytest.raises(AttributeError, match="no analysis table or column nothing"):
        a.nothing
    with pytest.raises(AttributeError, match="has no column nothing"):
        a.C_n.nothing


def test_analyze_is_the_cli_analyze(ss, rundir, tmp_path):
    # One directory (summary.json names it): the CLI's tables set aside,
    # then Python's in their place.
    d = tmp_path / "run"
    shutil.copytree(rundir, d)
    shutil.rmtree(d / "analysis")
    cli("analyze", d, "--what", "nematic_correlation,orientation")
    shutil.move(d / "analysis", tmp_path / "cli")
    a = ss.analyze(d, what="nematic_correlation,orientation")
    assert_same_files(d / "analysis", tmp_path / "cli")
    assert "nematic_correlation" in a.tables and "orientation_distribution" in a.tables


def test_analyze_errors(ss, rundir, tmp_path):
    with pytest.raises(ValueError, match='unknown observable "bogus"'):
        ss.analyze(rundir, what="bogus")
    with pytest.raises(FileNotFoundError, match="no analysis directory"):
        ss.read_analysis(tmp_path)
    with pytest.raises((ValueError, OSError)):
        ss.analyze(tmp_path)
