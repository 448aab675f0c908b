"""spheroshear from Python: scenes, the engine's state and its analysis.

The same engine and run loop as the command line (docs/python.md):

    import spheroshear as ss
    scene = ss.Scene.load("examples/accuracy/disks_phi0.85.toml")
    scene["run.strain"] = 0.5              # the CLI's --set, same checks
    sim = ss.Simulation(scene, threads=1)
    sim.run(out="RUNDIR")                  # the CLI's files, byte for byte
    s = sim.state                          # read-only arrays of this state
    tables = ss.analyze("RUNDIR")          # the analyze command's CSVs as arrays
"""
import copy as _copy
import os as _os
import tomllib as _tomllib

from . import _core
from ._core import NumericalError, Scene, Simulation, StaleStateError, State
from .analysis import Analysis, Table, analyze, read_analysis

__version__ = _core.__version__
__all__ = ["Scene", "Simulation", "State", "NumericalError", "StaleStateError",
           "Analysis", "Table", "analyze", "read_analysis", "columns"]


def columns():
    """The columns of timeseries.csv (and the keys of Simulation.measure()), in order."""
    return list(_core._columns())


def _scene_dict(self):
    """The resolved scene (every key, defaults included) as nested dicts."""
    return _tomllib.loads(self.to_toml())


def _scene_getitem(self, key):
    """scene["section.key"]: the resolved value of one key; scene["section"]: its table."""
    node = _scene_dict(self)
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise KeyError(key)
        node = node[part]
    return node


def _scene_save(self, path):
    """Writes the resolved scene as TOML (what `spheroshear run` reads)."""
    with open(_os.fspath(path), "w", encoding="utf-8") as f:
        f.write(self.to_toml())


def _scene_repr(self):
    return "spheroshear.Scene(source=%r, overrides=%r)" % (self.source, self.overrides)


Scene.__getitem__ = _scene_getitem
Scene.to_dict = _scene_dict
Scene.save = _scene_save
Scene.copy = lambda self: _copy.copy(self)
Scene.__repr__ = _scene_repr
