#!/usr/bin/python3
"""Snapshots and animations of a spheroshear run, drawn as in the seed's figures.

  /usr/bin/python3 scripts/render.py SOURCE [--frame K | --all] [--out DIR]
                   [--animate gif|mp4] [--field] [--grid G] [--every N]
                   [--fps F] [--dpi D]

  (or `spheroshear render SOURCE [args...]`)

SOURCE is a run directory (its trajectory.gsd is used) or a GSD file.
Without --animate: one PNG per chosen frame, DIR/frame-KKKKK.png (--frame K,
default -1 = the last; --all = every frame). With --animate: one animation of
every N-th frame (--every, default 1), DIR/trajectory.gif (Pillow) or
DIR/trajectory.mp4 (needs /usr/bin/ffmpeg; without it, exit code 2). DIR
defaults to RUN_DIR/render (next to the GSD file for a file).

Particles are drawn true to scale as spherocylinders: big in blue hues, small
in red hues, a single size in a spread of hues; particles with asphericity
alpha = A/R < 0.1 (nearly circular) get a spine line so that their
orientation shows. --field overlays the local nematic order: one bar per cell
of a G x G grid (default 12), of length proportional to the cell's S2 (a full
bar, S2 = 1, is 0.9 of the cell) along its theta2. The field is read from
RUN_DIR/analysis/nematic_field.csv when that holds the frame (matched by
strain, so tables of `spheroshear analyze` and of the online [sample]
analysis both work, with their own grid), else computed from the frame.
Lengths are in units of 2R_s; the title gives the strain.

Exit codes: 0 done, 2 bad request (no such frame, no trajectory, no ffmpeg).
Needs Debian's python3-gsd, python3-matplotlib and python3-pil, hence
/usr/bin/python3. Shapes come from particles/type_shapes as spheroshear writes
them (a rounded rectangle: R = rounding_radius + max|vertex y|, A = max|vertex
x|; a sphere for disks); positions from spheroshear's exact float64 log
chunks when present, else from the hoomd position and orientation.
"""

import argparse
import colorsys
import csv
import json
import math
import os
import sys

import gsd.hoomd
import matplotlib

matplotlib.use("Agg")
import matplotlib.patheffects as patheffects  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402

CAP_POINTS = 12  # vertices per semicircular cap
ROUND_ALPHA = 0.1  # below this asphericity a spine line shows the orientation
FIG_WIDTH = 8.0  # inches; the height follows the box


class Failure(Exception):
    """A bad request: reported on stderr, exit code 2."""


# ------------------------------------------------------------------ shapes ---


def shape_of(text):
    """(R, A) of one particles/type_shapes entry."""
    j = json.loads(text) if isinstance(text, str) else text
    if j.get("type") == "Sphere":
        return j["diameter"] / 2.0, 0.0
    verts = j["vertices"]
    a = max(abs(v[0]) for v in verts)
    e = max(abs(v[1]) for v in verts)
    return j.get("rounding_radius", 0.0) + e, a


def outline(x, y, theta, radius, half_length):
    """Vertices of a spherocylinder's outline (caps and straight sides)."""
    ux, uy = math.cos(theta), math.sin(theta)
    pts = []
    # Counterclockwise: the cap around the +u end, then the one around -u.
    for end, start in ((half_length, theta - math.pi / 2), (-half_length, theta + math.pi / 2)):
        cx, cy = x + end * ux, y + end * uy
        for k in range(CAP_POINTS + 1):
            phi = start + math.pi * k / CAP_POINTS
            pts.append((cx + radius * math.cos(phi), cy + radius * math.sin(phi)))
    return pts


def hue_spread(kind, count, seed=1):
    """Colours: blue hues (big), red hues (small) or any hue (single size)."""
    rng = numpy.random.default_rng(seed)
    out = []
    for _ in range(count):
        if kind == "big":
            h = 0.58 + 0.06 * rng.uniform(-1, 1)
        elif kind == "small":
            h = (0.0 + 0.04 * rng.uniform(-1, 1)) % 1.0
        else:
            h = rng.uniform(0, 1)
        s = 0.55 + 0.3 * rng.uniform()
        v = 0.7 + 0.25 * rng.uniform()
        out.append(colorsys.hsv_to_rgb(h, s, v))
    return out


# ------------------------------------------------------------------ frames ---


class Frame:
    """What a picture needs of one GSD frame, in the simulation frame [0, lx) x [0, ly)."""

    def __init__(self, index, f):
        self.index = index
        self.lx, self.ly, _, self.xy = (float(v) for v in f.configuration.box[:4])
        log = getattr(f, "log", {}) or {}
        if "configuration/box_f64" in log:
            b = numpy.asarray(log["configuration/box_f64"], dtype=float).reshape(-1)
            self.lx, self.ly, self.xy = float(b[0]), float(b[1]), float(b[2])  # [Lx, Ly, xy]
        self.types = list(f.particles.types)
        self.shapes = [shape_of(t) for t in f.particles.type_shapes]
        self.typeid = numpy.asarray(f.particles.typeid)
        if "particles/position_f64" in log and "particles/theta_f64" in log:
            self.pos = numpy.asarray(log["particles/position_f64"], dtype=float).reshape(-1, 2)
            self.theta = numpy.asarray(log["particles/theta_f64"], dtype=float).reshape(-1)
        else:
            # Hoomd's centred box, moved to start at the origin (another
            # periodic image of the same particles).
            self.pos = numpy.asarray(f.particles.position, dtype=float)[:, :2] + [self.lx / 2, self.ly / 2]
            q = numpy.asarray(f.particles.orientation, dtype=float)
            self.theta = 2 * numpy.arctan2(q[:, 3], q[:, 0])
        self.strain = float(numpy.asarray(log["strain"]).reshape(-1)[0]) if "strain" in log else None
        self.step = int(f.configuration.step)


def gsd_path(source):
    path = os.path.join(source, "trajectory.gsd") if os.path.isdir(source) else source
    if not os.path.exists(path):
        if os.path.isdir(source):
            raise Failure(f"{source}: no trajectory.gsd; set output.trajectory_every_strain > 0 in the scene")
        raise Failure(f"{source}: no such file or directory")
    return path


def frame_count(path):
    with gsd.hoomd.open(path, "rb") as traj:
        return len(traj)


def resolve_index(path, index, n_frames):
    if n_frames == 0:
        raise Failure(f"{path} holds no frames")
    k = index if index >= 0 else n_frames + index
    if not 0 <= k < n_frames:
        raise Failure(f"{path} has {n_frames} frames (0..{n_frames - 1}), no frame {index}")
    return k


def read_frames(path, indices):
    with gsd.hoomd.open(path, "rb") as traj:
        for k in indices:
            yield Frame(k, traj[k])


# ------------------------------------------------------------------- field ---


def field_from_frame(fr, grid):
    """(x, y, S2, theta2) per cell of a grid x grid division of the box, as the analysis does."""
    ci = numpy.clip((fr.pos[:, 0] / fr.lx * grid).astype(int), 0, grid - 1)
    cj = numpy.clip((fr.pos[:, 1] / fr.ly * grid).astype(int), 0, grid - 1)
    cell = cj * grid + ci
    c = numpy.bincount(cell, numpy.cos(2 * fr.theta), grid * grid)
    s = numpy.bincount(cell, numpy.sin(2 * fr.theta), grid * grid)
    n = numpy.bincount(cell, None, grid * grid)
    with numpy.errstate(invalid="ignore", divide="ignore"):
        s2 = numpy.where(n > 0, numpy.hypot(c, s) / n, numpy.nan)
    t2 = 0.5 * numpy.arctan2(s, c)
    idx = numpy.arange(grid * grid)
    x = (idx % grid + 0.5) * fr.lx / grid
    y = (idx // grid + 0.5) * fr.ly / grid
    return x, y, s2, t2, grid


def read_field_table(source):
    """RUN_DIR/analysis/nematic_field.csv as columns, or None."""
    if not os.path.isdir(source):
        return None
    path = os.path.join(source, "analysis", "nematic_field.csv")
    if not os.path.exists(path):
        return None
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        return None
    head = rows[0]
    try:
        cols = {name: numpy.array([float(r[c]) for r in rows[1:]]) for c, name in enumerate(head)}
    except (ValueError, IndexError):
        return None
    need = ("strain", "i", "x_over_2Rs", "y_over_2Rs", "S2", "theta2_rad")
    return cols if all(n in cols for n in need) else None


def field_of(fr, table, grid):
    """The field of frame fr: from the analysis table when it has the frame's strain, else computed."""
    if table is not None and fr.strain is not None:
        m = numpy.abs(table["strain"] - fr.strain) <= 1e-9 * max(1.0, abs(fr.strain))
        if m.any():
            g = int(round(table["i"][m].max())) + 1
            # One frame's cells only (several frames could share a strain).
            first = numpy.flatnonzero(m)[: g * g]
            return (table["x_over_2Rs"][first], table["y_over_2Rs"][first], table["S2"][first],
                    table["theta2_rad"][first], g), "analysis/nematic_field.csv"
    return field_from_frame(fr, grid), "computed from the frame"


# ----------------------------------------------------------------- drawing ---


class Painter:
    """One figure, redrawn for each frame (animations keep its size)."""

    def __init__(self, first, dpi):
        self.dpi = dpi
        # Even pixel counts (H.264 needs them): FIG_WIDTH * dpi wide, the
        # box's aspect plus room for the labels high.
        aspect = first.ly / first.lx
        h_px = 2 * round((FIG_WIDTH * aspect + 0.8) * dpi / 2)
        self.fig = plt.figure(figsize=(FIG_WIDTH, (h_px + 0.01) / dpi), dpi=dpi)
        self.ax = self.fig.add_subplot(1, 1, 1)
        self.colour_of = {}
        for t, name in enumerate(first.types):
            idx = numpy.flatnonzero(first.typeid == t)
            kind = name if name in ("big", "small") else "other"
            for i, c in zip(idx, hue_spread(kind, len(idx), seed=17 + t)):
                self.colour_of[i] = c

    def draw(self, fr, field=None, field_note="", name=""):
        ax = self.ax
        ax.clear()
        lx, ly = fr.lx, fr.ly
        # The rectangle [0, lx) x [0, ly) tiles the plane under the
        # Lees-Edwards translations (lx, 0) and (xy ly, ly): drawn as the box,
        # the particles clipped to it.
        offset = fr.xy * ly
        polys, colours, spines = [], [], []
        for i in range(len(fr.typeid)):
            r, a = fr.shapes[fr.typeid[i]]
            x, y = fr.pos[i]
            reach = a + r
            round_ = a < ROUND_ALPHA * r
            ux, uy = math.cos(fr.theta[i]), math.sin(fr.theta[i])
            for sy in (-1, 0, 1):
                for sx in (-2, -1, 0, 1, 2):
                    xs = x + sx * lx + sy * offset
                    ys = y + sy * ly
                    if xs + reach < 0 or xs - reach > lx or ys + reach < 0 or ys - reach > ly:
                        continue
                    polys.append(outline(xs, ys, fr.theta[i], r, a))
                    colours.append(self.colour_of.get(i, (0.5, 0.5, 0.5)))
                    if round_:
                        h = 0.85 * reach
                        spines.append([(xs - h * ux, ys - h * uy), (xs + h * ux, ys + h * uy)])
        area = sum(math.pi * fr.shapes[t][0] ** 2 + 4 * fr.shapes[t][0] * fr.shapes[t][1] for t in fr.typeid)
        box = plt.Rectangle((0, 0), lx, ly, fill=False, edgecolor="k", linewidth=1.0)
        coll = PolyCollection(polys, facecolors=colours, edgecolors="k", linewidths=0.2)
        ax.add_collection(coll)
        ax.add_patch(box)
        coll.set_clip_path(box)
        if spines:
            sc = LineCollection(spines, colors="k", linewidths=0.8)
            ax.add_collection(sc)
            sc.set_clip_path(box)
        if field is not None:
            fx, fy, s2, t2, g = field
            cell = 0.9 * min(lx, ly) / g
            bars = []
            for x, y, s, t in zip(fx, fy, s2, t2):
                if not numpy.isfinite(s):
                    continue
                h = 0.5 * cell * s
                bars.append([(x - h * math.cos(t), y - h * math.sin(t)), (x + h * math.cos(t), y + h * math.sin(t))])
            bc = LineCollection(bars, colors="k", linewidths=2.6, capstyle="round", zorder=5)
            bc.set_path_effects([patheffects.withStroke(linewidth=4.6, foreground="white")])
            ax.add_collection(bc)
        pad = 0.02 * max(lx, ly)
        ax.set_xlim(-pad, lx + pad)
        ax.set_ylim(-pad, ly + pad)
        ax.set_aspect("equal")
        ax.set_xlabel("x / 2R_s")
        ax.set_ylabel("y / 2R_s")
        strain = f"strain γ = {fr.strain:.4g}" if fr.strain is not None else f"step {fr.step}"
        title = (f"{strain}   ({name} frame {fr.index}: N = {len(fr.typeid)}, φ = {area / (lx * ly):.4f}, "
                 f"box {lx:.4g} × {ly:.4g})")
        if field is not None:
            title += f"\nbars: local S2 along θ2 on a {field[4]}×{field[4]} grid ({field_note})"
        ax.set_title(title, fontsize=9)
        self.fig.tight_layout()


# -------------------------------------------------------------------- main ---


def snapshot(path, index, out_png, dpi=150, field=False, grid=12, source=None):
    """Draws frame `index` (negative: from the end) of GSD `path` to `out_png`; returns the frame index.

    Kept as a function for scripts/snapshot.py.
    """
    k = resolve_index(path, index, frame_count(path))
    table = read_field_table(source) if field and source else None
    fr = next(read_frames(path, [k]))
    p = Painter(fr, dpi)
    fld, note = field_of(fr, table, grid) if field else (None, "")
    p.draw(fr, fld, note, os.path.basename(path))
    p.fig.savefig(out_png, dpi=dpi)
    plt.close(p.fig)
    return k


def main(argv=None):
    p = argparse.ArgumentParser(prog="render.py", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    p.add_argument("source", help="run directory or GSD file")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--frame", type=int, default=-1, help="frame index, negative from the end (default -1)")
    which.add_argument("--all", action="store_true", help="every frame")
    p.add_argument("--out", help="output directory (default RUN_DIR/render)")
    p.add_argument("--animate", choices=("gif", "mp4"), help="one animation of the frames instead of PNGs")
    p.add_argument("--field", action="store_true", help="overlay the local S2 field as bars")
    p.add_argument("--grid", type=int, default=12, help="cells per side of a computed field (default 12)")
    p.add_argument("--every", type=int, default=1, help="animation: every N-th frame (default 1)")
    p.add_argument("--fps", type=float, default=8, help="animation frames per second (default 8)")
    p.add_argument("--dpi", type=int, help="resolution (default 150 for PNG, 80 for animations)")
    args = p.parse_args(argv)
    try:
        if args.grid < 1 or args.every < 1 or not args.fps > 0 or (args.dpi is not None and args.dpi < 10):
            raise Failure("--grid and --every must be >= 1, --fps > 0, --dpi >= 10")
        path = gsd_path(args.source)
        out = args.out or (os.path.join(args.source, "render") if os.path.isdir(args.source)
                           else os.path.dirname(os.path.abspath(path)))
        n = frame_count(path)
        if args.animate:
            if args.animate == "mp4" and not os.path.exists("/usr/bin/ffmpeg"):
                raise Failure("--animate mp4 needs /usr/bin/ffmpeg, which is not installed "
                              "(apt-get install ffmpeg); --animate gif needs only Pillow")
            if n == 0:
                raise Failure(f"{path} holds no frames")
            indices = list(range(0, n, args.every))
        elif args.all:
            indices = list(range(n))
            if n == 0:
                raise Failure(f"{path} holds no frames")
        else:
            indices = [resolve_index(path, args.frame, n)]
        os.makedirs(out, exist_ok=True)
        table = read_field_table(args.source) if args.field else None
        dpi = args.dpi or (80 if args.animate else 150)
        name = os.path.basename(path)
        painter = None
        notes = set()
        if args.animate:
            from matplotlib import animation
            target = os.path.join(out, "trajectory." + args.animate)
            if args.animate == "gif":
                writer = animation.PillowWriter(fps=args.fps)
            else:
                matplotlib.rcParams["animation.ffmpeg_path"] = "/usr/bin/ffmpeg"
                writer = animation.FFMpegWriter(fps=args.fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
            for fr in read_frames(path, indices):
                if painter is None:
                    painter = Painter(fr, dpi)
                    writer.setup(painter.fig, target, dpi=dpi)
                fld, note = field_of(fr, table, args.grid) if args.field else (None, "")
                notes.add(note)
                painter.draw(fr, fld, note, name)
                writer.grab_frame()
            writer.finish()
            plt.close(painter.fig)
            print(target)
        else:
            for fr in read_frames(path, indices):
                if painter is None:
                    painter = Painter(fr, dpi)
                fld, note = field_of(fr, table, args.grid) if args.field else (None, "")
                notes.add(note)
                painter.draw(fr, fld, note, name)
                target = os.path.join(out, f"frame-{fr.index:05d}.png")
                painter.fig.savefig(target, dpi=dpi)
                print(target)
            plt.close(painter.fig)
        if args.field:
            print("field: " + "; ".join(sorted(notes)))
        return 0
    except Failure as e:
        print(f"render.py: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
