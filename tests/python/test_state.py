"""sim.state: read-only views on the engine's own arrays of one state (no
copies), valid until the next step; the checked setter; measure()."""
import numpy as np
import pytest

from conftest import DISKS, DISKS_SET, MONO, MONO_SET, RODS, RODS_SET, scene


def test_views_shape_dtype_readonly(ss):
    sim = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1)
    s = sim.state
    n = sim.n
    assert n == 64
    for name, shape in (("position", (n, 2)), ("theta", (n,)), ("force", (n, 2)), ("torque", (n,)),
                        ("velocity", (n, 2)), ("angular_velocity", (n,)), ("box", (3,))):
        a = getattr(s, name)
        assert a.shape == shape and a.dtype == np.float64, name
        assert not a.flags.writeable, name
        with pytest.raises(ValueError):
            a[0] = 1.0
    assert s.strain == 0.0 and s.step == 0 and s.valid
    lx, ly, xy = s.box
    assert lx > 0 and ly > 0 and xy == 0.0
    assert np.all((s.position >= 0) & (s.position < [lx, ly]))
    # Overlapping rods at phi = 0.905 push each other.
    assert np.abs(s.force).max() > 0 and np.abs(s.torque).max() > 0


def test_views_are_the_engines_memory(ss):
    sim = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1)
    a, b = sim.state, sim.state
    assert a.position.ctypes.data == b.position.ctypes.data
    for name in ("position", "theta", "force", "torque", "velocity", "angular_velocity", "x", "y",
                 "fx", "fy", "vx", "vy"):
        v = getattr(a, name)
        # A view: numpy owns none of it, and it reads memory that another
        # array of the same state also reads.
        assert not v.flags.owndata and v.base is not None, name
    # The (n, 2) arrays are the components' memory, not a stacked copy.
    assert np.shares_memory(a.position[:, 0], a.x) and np.shares_memory(a.position[:, 1], a.y)
    assert a.position[:, 0].ctypes.data == a.x.ctypes.data
    assert a.position[:, 1].ctypes.data == a.y.ctypes.data
    assert a.force[:, 1].ctypes.data == a.fy.ctypes.data
    assert a.velocity[:, 0].ctypes.data == a.vx.ctypes.data
    np.testing.assert_array_equal(a.position, np.stack([a.x, a.y], axis=1))
    np.testing.assert_array_equal(a.force, np.stack([a.fx, a.fy], axis=1))
    np.testing.assert_array_equal(a.velocity, np.stack([a.vx, a.vy], axis=1))


def test_views_keep_the_simulation_alive_and_nothing_keeps_it_longer(ss):
    import gc
    import sys
    sim = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1)
    before = sys.getrefcount(sim)
    s = sim.state
    a, f = s.position, s.force
    assert sys.getrefcount(sim) > before  # the State and the views hold it
    del s, a, f
    gc.collect()
    # Nothing of the state (the simulation's own record of it included) holds
    # the simulation once the caller dropped it: no cycle.
    assert sys.getrefcount(sim) == before
    # A view outlives every other name of its simulation and stays readable.
    pos = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1).state.position
    gc.collect()
    assert pos.shape == (64, 2) and np.isfinite(pos).all()


def test_a_step_invalidates(ss):
    sim = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1)
    s = sim.state
    pos, vel = s.position, s.velocity
    kept = pos.copy()
    sim.run(strain=0.05, progress=False)
    assert not s.valid
    with pytest.raises(ss.StaleStateError, match="take sim.state again"):
        s.position
    with pytest.raises(ss.StaleStateError):
        s.strain
    now = sim.state
    assert now.valid and now.step == sim.step > 0
    assert not np.array_equal(now.position, kept)
    assert now.strain == pytest.approx(0.05)
    assert now.box[2] == pytest.approx(0.05)
    # No copy was made for the old State: its arrays are the engine's memory,
    # which now holds the new state (hence "valid until the next step").
    assert pos.ctypes.data == now.position.ctypes.data
    np.testing.assert_array_equal(pos, now.position)
    np.testing.assert_array_equal(vel, now.velocity)


def test_velocity_is_the_equation_of_motion(ss):
    # Overdamped, mobility 1 (kernels/integrate.hpp): v = F + (gamma_dot y, 0).
    sim = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    s = sim.state
    rate = sim.scene["physics.shear_rate"]
    np.testing.assert_allclose(s.velocity[:, 0], s.force[:, 0] + rate * s.position[:, 1], rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(s.velocity[:, 1], s.force[:, 1])
    np.testing.assert_array_equal(s.angular_velocity, 0.0)  # disks do not turn


def test_setter_keeps_the_neighbor_list_valid(ss):
    # Identical rods: moving every particle to another's place (a
    # permutation) must give the permuted forces, which a list built for the
    # old places would miss (every particle jumps across the box).
    sim = ss.Simulation(scene(ss, MONO, MONO_SET), threads=1)
    s = sim.state
    pos, theta, force, torque = s.position.copy(), s.theta.copy(), s.force.copy(), s.torque.copy()
    perm = np.random.default_rng(3).permutation(sim.n)
    sim.set_state(position=pos[perm], theta=theta[perm])
    assert not s.valid
    t = sim.state
    np.testing.assert_array_equal(t.position, pos[perm])
    np.testing.assert_array_equal(t.theta, theta[perm])
    np.testing.assert_allclose(t.force, force[perm], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(t.torque, torque[perm], rtol=1e-9, atol=1e-12)
    # The run goes on from the set state.
    sim.run(strain=0.05, progress=False)
    assert np.isfinite(sim.state.position).all()


def test_setter_folds_and_checks(ss):
    sim = ss.Simulation(scene(ss, DISKS, DISKS_SET), threads=1)
    s = sim.state
    lx, ly, _ = s.box
    p = s.position.copy()
    assert p[0, 0] + lx >= lx
    p[0] += [lx, 0.0]          # one box length to the right: the same place
    sim.set_state(position=p)
    assert not s.valid
    assert sim.state.position[0, 0] == pytest.approx(p[0, 0] - lx, abs=1e-12)
    th = np.full(sim.n, 3 * np.pi / 2)
    sim.set_state(theta=th)
    assert np.allclose(sim.state.theta, -np.pi / 2)
    with pytest.raises(ValueError, match=r"position must have shape \(64, 2\)"):
        sim.set_state(position=np.zeros((63, 2)))
    with pytest.raises(ValueError, match=r"theta must have shape \(64,\)"):
        sim.set_state(theta=np.zeros((64, 2)))
    bad = sim.state.position.copy()
    bad[5, 1] = np.nan
    with pytest.raises(ValueError, match="position of particle 5 is not finite"):
        sim.set_state(position=bad)
    bad_t = np.zeros(64)
    bad_t[7] = np.inf
    with pytest.raises(ValueError, match="theta of particle 7 is not finite"):
        sim.set_state(theta=bad_t)


def test_measure_is_a_timeseries_row(ss, tmp_path):
    sim = ss.Simulation(scene(ss, RODS, RODS_SET), threads=1)
    m = sim.measure()
    assert list(m) == ss.columns()
    assert m["step"] == 0 and m["Z"] > 0 and 0 <= m["S2"] <= 1
    sim.run(out=tmp_path / "py", progress=False)
    last = sim.measure()
    row = open(tmp_path / "py" / "timeseries.csv").read().splitlines()[-1].split(",")
    header = open(tmp_path / "py" / "timeseries.csv").readline().strip().split(",")
    assert header == ss.columns()
    for name, text in zip(header, row):
        if name in ("crossing_events",):
            continue  # counted on: measure() folds the counters as a sample does
        assert float(text) == last[name] or (np.isnan(last[name]) and text == "nan"), name
