"""The analysis of a run directory as numpy arrays: the CSV tables that
`spheroshear analyze` (or a run with [sample] observables) writes into
RUN_DIR/analysis, one Table per file (docs/analysis.md names them all)."""
import csv as _csv
import json as _json
import os as _os

import numpy as _np

from . import _core

# A column name found in several tables resolves to the first of these.
_PREFERRED = ("density_correlation_cuts", "nematic_correlation", "velocity_correlation",
              "angular_velocity_correlation", "orientation_distribution", "orientation_frames",
              "density_transverse", "flow_profile", "correlation_lengths")


class Table:
    """One CSV table: columns by name (t["C_n"] or t.C_n), float64 arrays for
    numeric columns (nan where the file says nan) and str arrays for the
    others (axis, method, note). Read-only arrays; where() selects rows."""

    def __init__(self, name, columns):
        self.name = name
        self._columns = columns
        for a in columns.values():
            a.flags.writeable = False

    @classmethod
    def read(cls, path):
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(_csv.reader(f))
        if not rows:
            raise ValueError("%s: empty table (no header)" % path)
        header, body = rows[0], rows[1:]
        columns = {}
        for j, name in enumerate(header):
            cells = [r[j] for r in body]
            try:
                columns[name] = _np.array([float(c) for c in cells], dtype=_np.float64)
            except ValueError:
                columns[name] = _np.array(cells, dtype=str)
        return cls(_os.path.splitext(_os.path.basename(path))[0], columns)

    @property
    def columns(self):
        return list(self._columns)

    def __getitem__(self, name):
        return self._columns[name]

    def __getattr__(self, name):
        try:
            return self.__dict__["_columns"][name]
        except KeyError:
            raise AttributeError("table %s has no column %s (columns: %s)"
                                 % (self.__dict__.get("name"), name, ", ".join(self.__dict__.get("_columns", {}))))

    def __contains__(self, name):
        return name in self._columns

    def __len__(self):
        return len(next(iter(self._columns.values()))) if self._columns else 0

    def where(self, **equal):
        """The rows whose columns equal the given values, e.g. t.where(axis="x")."""
        keep = _np.ones(len(self), dtype=bool)
        for k, v in equal.items():
            keep &= self._columns[k] == v
        return Table(self.name, {k: a[keep] for k, a in self._columns.items()})

    def to_dict(self):
        return dict(self._columns)

    def to_dataframe(self):
        """A pandas DataFrame of the table (needs pandas)."""
        import pandas
        return pandas.DataFrame(self.to_dict())

    def __repr__(self):
        return "Table(%s: %d rows; %s)" % (self.name, len(self), ", ".join(self._columns))


class Analysis:
    """The tables of RUN_DIR/analysis by file name (a.density_correlation_cuts)
    and, for a column name, the table that has it (a.C_n: the cuts of C_n;
    a column of several tables resolves to the first of _PREFERRED).
    summary: analysis/summary.json as a dict."""

    def __init__(self, dir, tables, summary):
        self.dir = dir
        self.tables = tables
        self.summary = summary

    def __getitem__(self, name):
        return self.tables[name]

    def __getattr__(self, name):
        tables = self.__dict__.get("tables", {})
        if name in tables:
            return tables[name]
        order = [t for t in _PREFERRED if t in tables] + sorted(t for t in tables if t not in _PREFERRED)
        for t in order:
            if name in tables[t]:
                return tables[t]
        raise AttributeError("no analysis table or column %s in %s (tables: %s)"
                             % (name, self.__dict__.get("dir"), ", ".join(sorted(tables))))

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(self.tables))

    def __repr__(self):
        return "Analysis(%s: %s)" % (self.dir, ", ".join(sorted(self.tables)))


def read_analysis(dir):
    """The tables already in RUN_DIR/analysis (a run's online [sample]
    analysis, or an earlier analyze), without computing anything."""
    dir = _os.fspath(dir)
    adir = _os.path.join(dir, "analysis")
    if not _os.path.isdir(adir):
        raise FileNotFoundError("%s: no analysis directory (run spheroshear.analyze(%r) first)" % (dir, dir))
    tables = {}
    for f in sorted(_os.listdir(adir)):
        if f.endswith(".csv"):
            t = Table.read(_os.path.join(adir, f))
            tables[t.name] = t
    summary = {}
    sp = _os.path.join(adir, "summary.json")
    if _os.path.exists(sp):
        with open(sp, encoding="utf-8") as f:
            summary = _json.load(f)
    return Analysis(dir, tables, summary)


def analyze(dir, what="all", from_strain=None):
    """Computes the observables of a run directory from its trajectory.gsd,
    as `spheroshear analyze DIR --what ...` does (the same code, the same
    files in DIR/analysis), and returns them as an Analysis. what: "all", a
    name or a list of names (docs/analysis.md). Raises ValueError for a bad
    request, OSError when a file cannot be read."""
    if isinstance(what, str):
        what = [w for w in what.split(",") if w]
    _core._analyze_run(_os.fspath(dir), list(what), from_strain)
    return read_analysis(dir)
