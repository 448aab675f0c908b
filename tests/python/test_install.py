"""cmake --install puts the package into the prefix's site-packages, and it
imports and runs from there."""
import os
import subprocess
import sys

import pytest

BUILD = os.environ.get("SPHEROSHEAR_BUILD_DIR")


@pytest.mark.skipif(not BUILD, reason="SPHEROSHEAR_BUILD_DIR not set (ctest sets it)")
def test_installed_package_imports(tmp_path):
    prefix = tmp_path / "prefix"
    subprocess.run(["cmake", "--install", BUILD, "--prefix", str(prefix)], check=True, capture_output=True)
    site = prefix / "lib" / ("python%d.%d" % sys.version_info[:2]) / "site-packages"
    assert (site / "spheroshear" / "__init__.py").exists()
    code = ("import spheroshear as ss; s = ss.Simulation(ss.Scene({'system': {'n': 16, 'packing_fraction': 0.8,"
            " 'asphericity': 0.0}, 'run': {'strain': 0.05, 'discard_strain': 0.01}}), threads=1);"
            " s.run(progress=False); print(ss.__file__, s.strain)")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    where, strain = p.stdout.split()
    assert where.startswith(str(site)) and float(strain) == pytest.approx(0.05)
