"""A first session with spheroshear from Python (docs/python.md walks through it).

Shears 256 bidisperse rods (alpha = 4, phi = 0.905) to strain 3, writes the
run directory the CLI would, measures a custom observable through a
callback, and plots S2 and theta2 against strain.

    PYTHONPATH=build/python python3 examples/python/shear_quickstart.py [OUT_DIR]

A few seconds on one core here. OUT_DIR (default: quickstart_run) must not
hold a run yet; the figure is OUT_DIR/s2_theta2.png.
"""
import os
import sys

import matplotlib
matplotlib.use("Agg")  # a file, no window: runs anywhere
import matplotlib.pyplot as plt
import numpy as np

import spheroshear as ss

here = os.path.dirname(os.path.abspath(__file__))
out = sys.argv[1] if len(sys.argv) > 1 else "quickstart_run"

# The paper's scene, scaled down with the CLI's --set (same checks, same messages).
scene = ss.Scene.load(os.path.join(here, "..", "paper", "sec3_bidisperse_a4_phi0.905.toml"))
scene["system.n"] = 256
scene["physics.shear_rate"] = 2e-3
scene["run.discard_strain"] = 1.0
scene["run.checkpoint_every_strain"] = 1.0
scene["output.trajectory_every_strain"] = 0.0
scene["sample.observables"] = []

sim = ss.Simulation(scene, threads=1)

# A custom observable: the mean overlap force per particle, every 0.05 strain.
custom = []


def mean_force(s):
    st = s.state  # read-only arrays of this state (valid until the next step)
    custom.append((st.strain, np.linalg.norm(st.force, axis=1).mean()))


sim.every(strain=0.05, call=mean_force)
sim.run(strain=3.0, out=out)  # progress on stderr; the CLI's files in `out`

# S2 and theta2 against strain from the run's timeseries.csv.
ts = np.genfromtxt(os.path.join(out, "timeseries.csv"), delimiter=",", names=True)
now = sim.measure()  # the same columns, of the final state
print("final: strain %.3f  S2 %.3f  theta2 %.3f rad  Z %.2f  p %.4g"
      % (now["strain"], now["S2"], now["theta2"], now["Z"], now["pressure"]))

fig, ax = plt.subplots(3, 1, sharex=True, figsize=(6, 7))
ax[0].plot(ts["strain"], ts["S2"])
ax[0].set_ylabel("$S_2$")
ax[1].plot(ts["strain"], ts["theta2"])
ax[1].set_ylabel(r"$\theta_2$ (rad)")
c = np.array(custom)
ax[2].plot(c[:, 0], c[:, 1], "o-", ms=3)
ax[2].set_ylabel(r"$\langle |F_i| \rangle$")
ax[2].set_xlabel(r"strain $\gamma$")
fig.tight_layout()
fig.savefig(os.path.join(out, "s2_theta2.png"), dpi=100)
print("wrote", os.path.join(out, "s2_theta2.png"))
