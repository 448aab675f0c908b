"""Simulation.run on the CLI's loop: the same bytes, resume, Ctrl-C,
numerical failures, threads, the GIL, progress."""
import json
import os
import signal
import threading

import numpy as np
import pytest

from conftest import DISKS, DISKS_SET, RODS, RODS_SET, assert_same_files, cli, scene, sets


def test_run_writes_the_cli_files_byte_for_byte(ss, tmp_path):
    # Rods with every trigger: samples, GSD frames with extras, online
    # analysis, checkpoints.
    s = scene(ss, RODS, RODS_SET)
    s["output.per_particle"] = ["velocity", "angular_velocity", "force", "torque"]
    sim = ss.Simulation(s, threads=1)
    sim.run(out=str(tmp_path / "py"), progress=False)
    cli("run", RODS, *sets(RODS_SET), "--set", 'output.per_particle=["velocity","angular_velocity","force","torque"]',
        "--threads", "1", "--quiet", "--out", tmp_path / "cli")
    names = assert_same_files(tmp_path / "py", tmp_path / "cli")
    for f in ("timeseries.csv", "summary.json", "trajectory.gsd", "checkpoint.bin", "scene.toml",
              "analysis/density_correlation_cuts.csv"):
        assert f in names
    run = json.load(open(tmp_path / "py" / "run.json"))
    assert run["status"] == "done" and run["threads"] == 1


def test_run_strain_is_the_cli_set_run_strain(ss, tmp_path):
    sim = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    sim.run(strain=0.4, out=tmp_path / "py", progress=False)
    assert sim.strain == pytest.approx(0.4)
    cli("run", DISKS, *sets(DISKS_SET), "--set", "run.strain=0.4", "--threads", "1", "--quiet",
        "--out", tmp_path / "cli")
    assert_same_files(tmp_path / "py", tmp_path / "cli")


def test_resume_continues_as_the_cli(ss, tmp_path):
    # The CLI: a run to 0.3, then resume --strain 0.6.
    cli("run", DISKS, *sets(DISKS_SET), "--set", "run.strain=0.3", "--threads", "1", "--quiet",
        "--out", tmp_path / "cli")
    cli("resume", tmp_path / "cli", "--strain", "0.6", "--threads", "1", "--quiet")
    # Python: the same through Simulation.resume ...
    sim = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    sim.run(strain=0.3, out=tmp_path / "py", progress=False)
    again = ss.Simulation.resume(tmp_path / "py", threads=1)
    assert again.step == sim.step and again.dir == str(tmp_path / "py")
    assert again.finished
    before = open(tmp_path / "py" / "run.json").read()
    again.run(progress=False)  # finished work is never rewritten
    assert open(tmp_path / "py" / "run.json").read() == before
    again.run(strain=0.6, progress=False)
    assert not again.finished
    assert_same_files(tmp_path / "py", tmp_path / "cli")
    # ... and in one session, the directory kept open between runs.
    one = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    one.run(strain=0.3, out=tmp_path / "one", progress=False)
    one.run(strain=0.6, progress=False)
    assert_same_files(tmp_path / "one", tmp_path / "cli",
                      only=["timeseries.csv", "summary.json", "checkpoint.bin", "scene.toml"])
    # And a straight run to 0.6 has the same time series.
    cli("run", DISKS, *sets(DISKS_SET), "--threads", "1", "--quiet", "--out", tmp_path / "straight")
    assert_same_files(tmp_path / "py", tmp_path / "straight", only=["timeseries.csv", "summary.json"])


def test_a_run_without_directory_reaches_the_same_state(ss, tmp_path):
    a = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1)
    a.run(strain=0.3, progress=False)
    b = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1)
    b.run(strain=0.3, out=tmp_path / "b", progress=False)
    assert a.step == b.step
    np.testing.assert_array_equal(a.state.position, b.state.position)
    np.testing.assert_array_equal(a.state.theta, b.state.theta)


def test_ctrl_c_from_a_callback_leaves_a_resumable_run(ss, tmp_path):
    sim = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    fired = []

    def interrupt(s):
        fired.append(s.step)
        if len(fired) == 3:
            os.kill(os.getpid(), signal.SIGINT)

    sim.every(strain=0.05, call=interrupt)
    with pytest.raises(KeyboardInterrupt):
        sim.run(out=tmp_path / "py", progress=False)
    assert sim.strain < 0.6
    # Consistent: the checkpoint is of the state the simulation stopped in.
    back = ss.Simulation.resume(tmp_path / "py", threads=1)
    assert back.step == sim.step
    np.testing.assert_array_equal(back.state.position, sim.state.position)
    assert json.load(open(tmp_path / "py" / "run.json"))["status"] == "interrupted"
    back.run(progress=False)
    cli("run", DISKS, *sets(DISKS_SET), "--threads", "1", "--quiet", "--out", tmp_path / "cli")
    assert_same_files(tmp_path / "py", tmp_path / "cli",
                      only=["timeseries.csv", "summary.json", "checkpoint.bin", "scene.toml"])


def test_ctrl_c_while_the_engine_runs(ss, tmp_path):
    # SIGINT from another thread while run() is in C++ without the GIL: the
    # loop sees it at the next chunk end.
    s = scene(ss, DISKS, DISKS_SET)
    s["run.strain"] = 1000.0
    sim = ss.Simulation(s, threads=1)
    started = threading.Event()
    sim.every(steps=5000, call=lambda _: started.set())

    def kill():
        started.wait(60)
        os.kill(os.getpid(), signal.SIGINT)

    t = threading.Thread(target=kill)
    t.start()
    with pytest.raises(KeyboardInterrupt):
        sim.run(out=tmp_path / "py", progress=False)
    t.join()
    assert 0 < sim.strain < 1000
    back = ss.Simulation.resume(tmp_path / "py", threads=1)
    assert back.step == sim.step
    # The time series holds every sample up to the interruption, and resume
    # cut nothing (the checkpoint's count is the file's).
    rows = sum(1 for _ in open(tmp_path / "py" / "timeseries.csv")) - 1
    every = round(0.01 / (2e-3 * 0.02))
    assert rows == sim.step // every + 1
    # Without a directory, an interrupted run continues to the same state.
    a = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    a.every(steps=2500, call=lambda x: os.kill(os.getpid(), signal.SIGINT) if x.step == 5000 else None)
    with pytest.raises(KeyboardInterrupt):
        a.run(progress=False)
    assert a.step == 5000
    a.run(progress=False)
    b = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    b.run(progress=False)
    np.testing.assert_array_equal(a.state.position, b.state.position)


def test_numerical_failure_is_its_own_exception(ss, tmp_path):
    s = scene(ss, DISKS, DISKS_SET)
    s["integrator.dt"] = 3.0
    sim = ss.Simulation(s, threads=1)
    with pytest.raises(ss.NumericalError, match="integrator.dt = 3") as err:
        sim.run(out=tmp_path / "py", progress=False)
    assert isinstance(err.value, RuntimeError)
    assert json.load(open(tmp_path / "py" / "run.json"))["status"] == "numerical failure"
    p = cli("run", DISKS, *sets(DISKS_SET), "--set", "integrator.dt=3.0", "--threads", "1", "--quiet",
            "--out", tmp_path / "cli", check=False)
    assert p.returncode == 3
    assert str(err.value).replace(str(tmp_path / "py"), "D") in p.stderr.replace(str(tmp_path / "cli"), "D")


def test_threads_are_honoured_and_change_no_bit(ss):
    one = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1)
    two = ss.Simulation(scene(ss, RODS, RODS_SET), threads=2)
    serial = ss.Simulation(scene(ss, RODS, RODS_SET), threads=0)
    assert (one.threads, two.threads, serial.threads) == (1, 2, 0)
    for sim in (one, two, serial):
        sim.run(strain=0.2, progress=False)
    np.testing.assert_array_equal(one.state.position, two.state.position)
    np.testing.assert_array_equal(one.state.position, serial.state.position)


def test_threads_is_an_upper_bound_the_run_tunes_under(ss, tmp_path):
    # As the CLI: threads=N is tuned by measurement up to N, fixed_threads=N
    # is N throughout; run.json says which.
    import json
    import os
    s = scene(ss, RODS, RODS_SET)
    ss.Simulation(s, threads=2).run(out=tmp_path / "tuned", progress=False)
    ss.Simulation(s, fixed_threads=2).run(out=tmp_path / "fixed", progress=False)
    tuned = json.load(open(tmp_path / "tuned" / "run.json"))
    fixed = json.load(open(tmp_path / "fixed" / "run.json"))
    assert "thread_tuning" not in fixed and fixed["threads"] == 2
    if (os.cpu_count() or 1) >= 2:
        t = tuned["thread_tuning"]
        assert t["candidates"][0] == 1 and max(t["candidates"]) <= 2
    for f in ("timeseries.csv", "summary.json", "checkpoint.bin"):
        assert (tmp_path / "tuned" / f).read_bytes() == (tmp_path / "fixed" / f).read_bytes(), f
    with pytest.raises(ValueError, match="exclude each other"):
        ss.Simulation(s, threads=2, fixed_threads=1)
    with pytest.raises(ValueError, match="fixed_threads = -1"):
        ss.Simulation(s, fixed_threads=-1)


def test_the_gil_is_released_while_the_engine_runs(ss):
    # A Python thread counts while run() steps; with the GIL held through the
    # run it could not count at all (progress and callbacks are off, so
    # nothing but the interrupt poll takes the GIL back).
    s = scene(ss, DISKS, DISKS_SET)
    s["run.strain"] = 3.0
    sim = ss.Simulation(s, threads=1)
    count = [0]
    stop = threading.Event()
    running = threading.Event()

    def counter():
        running.set()
        while not stop.is_set():
            count[0] += 1

    t = threading.Thread(target=counter)
    t.start()
    running.wait()
    before = count[0]
    sim.run(progress=False)
    during = count[0] - before
    stop.set()
    t.join()
    assert during > 1000


def test_progress_callable(ss):
    sim = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    seen = []
    sim.run(strain=0.3, progress=seen.append)
    assert seen and seen[-1]["last"] and seen[-1]["fraction"] == pytest.approx(1.0)
    assert [p["step"] for p in seen] == sorted(p["step"] for p in seen)
    assert all(set(p) == {"step", "strain", "fraction", "steps_per_second", "eta_seconds", "last"} for p in seen)


def test_progress_printer(ss, capsys):
    sim = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    sim.run(strain=0.1)
    err = capsys.readouterr().err
    assert err.startswith("\r[") and "100.0%" in err and err.endswith("\n")


def test_run_errors(ss, tmp_path):
    sim = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    with pytest.raises(ValueError, match="must be a positive number"):
        sim.run(strain=-1, progress=False)
    sim.run(strain=0.3, out=tmp_path / "a", progress=False)
    with pytest.raises(ValueError, match="the run has already reached strain"):
        sim.run(strain=0.25, progress=False)
    with pytest.raises(ValueError, match="one directory per simulation"):
        sim.run(out=tmp_path / "b", progress=False)
    other = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    with pytest.raises(ValueError, match="directory already holds a run"):
        other.run(out=tmp_path / "a", progress=False)
    with pytest.raises(ValueError, match="run.discard_strain"):
        ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1).run(strain=0.1, out=tmp_path / "c", progress=False)
    with pytest.raises(ValueError, match="no checkpoint.bin"):
        ss.Simulation.resume(tmp_path)
    with pytest.raises(ValueError, match="threads = -2"):
        ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=-2)
    with pytest.raises(OSError):
        ss.Simulation(str(tmp_path / "none.toml"))


def test_a_failed_write_is_an_oserror_that_says_what_survives(ss, tmp_path):
    # A file-size limit (as a full disk): the CLI's exit 4 is OSError here,
    # with the CLI's message; the run resumes from its checkpoint afterwards.
    import subprocess
    import sys
    code = r'''
import resource, signal, sys
import spheroshear as ss
sys.path.insert(0, sys.argv[2])
from conftest import DISKS, DISKS_SET, scene
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
sim = ss.Simulation(scene(ss, DISKS, DISKS_SET + ["run.strain=3.0", "run.checkpoint_every_strain=1.0"]), threads=1)
resource.setrlimit(resource.RLIMIT_FSIZE, (30000, 30000))
try:
    sim.run(out=sys.argv[1], progress=False)
except OSError as e:
    print("OSError:", e)
    sys.exit(0)
sys.exit(1)
'''
    d = tmp_path / "run"
    p = subprocess.run([sys.executable, "-c", code, str(d), os.path.dirname(__file__)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "cannot write" in p.stdout and "is lost: the checkpoint in %s is intact" % d in p.stdout
    back = ss.Simulation.resume(d, threads=1)
    back.run(progress=False)
    cli("run", DISKS, *sets(DISKS_SET), "--set", "run.strain=3.0", "--set", "run.checkpoint_every_strain=1.0",
        "--threads", "1", "--quiet", "--out", tmp_path / "cli")
    assert_same_files(d, tmp_path / "cli", only=["timeseries.csv", "summary.json", "checkpoint.bin"])
