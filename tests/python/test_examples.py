"""The scripts of examples/python run and make what they promise."""
import glob
import os
import subprocess
import sys

import pytest

from conftest import SRC

SCRIPTS = sorted(glob.glob(os.path.join(SRC, "examples", "python", "*.py")))


def test_there_are_examples():
    assert SCRIPTS


@pytest.mark.parametrize("script", SCRIPTS, ids=os.path.basename)
def test_example_runs(script, tmp_path):
    out = tmp_path / "run"
    p = subprocess.run([sys.executable, script, str(out)], capture_output=True, text=True,
                       env=dict(os.environ, MPLBACKEND="Agg"), timeout=600)
    assert p.returncode == 0, p.stderr
    assert (out / "timeseries.csv").exists() and (out / "summary.json").exists()
    pngs = list(out.glob("*.png"))
    assert pngs and all(f.stat().st_size > 1000 for f in pngs)
