"""sim.every: user callbacks as triggers of the run loop, on its schedule,
and the forces of a state computed once whoever asks."""
import os

import numpy as np
import pytest

from conftest import DISKS, DISKS_SET, RODS, RODS_SET, scene


def test_callbacks_fire_on_their_ticks(ss):
    sim = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    steps, strains = [], []
    sim.every(strain=0.05, call=lambda s: (steps.append(s.step), strains.append(s.strain)))
    fifth = []
    sim.every(steps=777, call=lambda s: fifth.append(s.step))
    sim.run(progress=False)
    per = round(0.05 / (2e-3 * 0.02))  # ticks of strain 0.05
    total = round(0.6 / (2e-3 * 0.02))
    assert steps == list(range(per, total + 1, per))
    assert strains == pytest.approx([k * 0.05 for k in range(1, len(steps) + 1)])
    assert fifth == list(range(777, total + 1, 777))


def test_a_callback_sees_the_sample_of_its_tick(ss, tmp_path):
    # At a sample tick a callback's measure() is the row the file gets: the
    # same state, the same cached measurement.
    sim = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1)
    seen = {}
    sim.every(strain=0.1, call=lambda s: seen.__setitem__(s.step, s.measure()))
    sim.run(out=tmp_path / "py", progress=False)
    lines = open(tmp_path / "py" / "timeseries.csv").read().splitlines()
    header = lines[0].split(",")
    rows = {int(float(r.split(",")[0])): r.split(",") for r in lines[1:]}
    assert len(seen) == 6
    for step, m in seen.items():
        for name, text in zip(header, rows[step]):
            assert float(text) == m[name] or (text == "nan" and np.isnan(m[name])), (step, name)


def test_a_custom_observable(ss):
    sim = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1)
    mean_force = []
    sim.every(strain=0.1, call=lambda s: mean_force.append(np.linalg.norm(s.state.force, axis=1).mean()))
    sim.run(progress=False)
    assert len(mean_force) == 6 and all(f > 0 for f in mean_force)


def test_forces_once_per_state(ss, tmp_path):
    # Samples every 0.02, frames every 0.1 with force and velocity extras,
    # online analysis every 0.1 (it needs velocities), the stability probe
    # at samples, and a callback reading the state's forces at 0.1: one
    # force evaluation per sampled state, none more.
    s = scene(ss, RODS, RODS_SET)
    s["output.per_particle"] = ["velocity", "force", "torque"]
    sim = ss.Simulation(s, threads=1)
    sim.every(strain=0.1, call=lambda x: x.state.force)
    sim.run(out=tmp_path / "py", progress=False)
    rows = sum(1 for _ in open(tmp_path / "py" / "timeseries.csv")) - 1
    assert rows == 31
    assert sim._evaluations == rows


def test_callback_errors(ss):
    sim = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    with pytest.raises(ValueError, match="give one of strain= or steps="):
        sim.every(call=print)
    with pytest.raises(ValueError, match="give one of strain= or steps="):
        sim.every(strain=0.1, steps=3, call=print)
    with pytest.raises(ValueError, match="strain = 0: must be a positive number"):
        sim.every(strain=0.0, call=print)
    with pytest.raises(ValueError, match="steps = 0: must be >= 1"):
        sim.every(steps=0, call=print)
    with pytest.raises(ValueError, match="no callback 99"):
        sim.remove_callback(99)
    # An exception in a callback ends run() with it, in a consistent state.
    calls = []

    def boom(s):
        calls.append(s.step)
        if len(calls) == 2:
            raise ZeroDivisionError("from the callback")

    k = sim.every(steps=500, call=boom)
    with pytest.raises(ZeroDivisionError, match="from the callback"):
        sim.run(progress=False)
    assert sim.step == 1000
    # run() from inside a callback is refused.
    sim.remove_callback(k)
    inner = sim.every(steps=500, call=lambda s: s.run())
    with pytest.raises(RuntimeError, match="already running"):
        sim.run(progress=False)
    sim.remove_callback(inner)
    sim.run(progress=False)
    assert sim.strain == pytest.approx(0.6)
    b = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    b.run(progress=False)
    np.testing.assert_array_equal(sim.state.position, b.state.position)
