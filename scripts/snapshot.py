#!/usr/bin/python3
"""Draws one frame of a spheroshear GSD file as spherocylinders, to scale.

  /usr/bin/python3 scripts/snapshot.py RUN_OR_GSD_FILE [--frame K] [--out PNG] [--dpi D]

RUN_OR_GSD_FILE is a GSD file or a run directory (its trajectory.gsd is
used); --frame picks the frame (default -1, the last); --out names the PNG
(default: the GSD file's name with the frame number and .png). Big particles
are drawn in blue hues and small ones in red hues, a single size in a spread of
hues (the seed's Sec. V snapshots); lengths are in units of 2 R_s.

Needs Debian's python3-gsd and python3-matplotlib, hence /usr/bin/python3.
Shapes come from particles/type_shapes as spheroshear writes them (a rounded
rectangle: R = rounding_radius + max|vertex y|, A = max|vertex x|; a sphere
for disks); positions from spheroshear's exact float64 log chunks when
present, else from the hoomd position and orientation.
"""

import argparse
import colorsys
import json
import math
import os
import sys

import gsd.hoomd
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

CAP_POINTS = 12  # vertices per semicircular cap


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


def read_frame(path, index):
    with gsd.hoomd.open(path, "rb") as traj:
        n_frames = len(traj)
        if n_frames == 0:
            sys.exit(f"snapshot.py: {path} holds no frames")
        k = index if index >= 0 else n_frames + index
        if not 0 <= k < n_frames:
            sys.exit(f"snapshot.py: {path} has {n_frames} frames, no frame {index}")
        return k, traj[k]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("source", help="GSD file or run directory")
    p.add_argument("--frame", type=int, default=-1, help="frame index, -1 = last")
    p.add_argument("--out", help="output PNG")
    p.add_argument("--dpi", type=int, default=150, help="resolution (default 150)")
    args = p.parse_args()

    path = args.source
    if os.path.isdir(path):
        path = os.path.join(path, "trajectory.gsd")
    k, f = read_frame(path, args.frame)
    out = args.out or f"{os.path.splitext(path)[0]}-frame{k}.png"

    lx, ly, _, xy = (float(v) for v in f.configuration.box[:4])
    types = list(f.particles.types)
    shapes = [shape_of(t) for t in f.particles.type_shapes]
    typeid = numpy.asarray(f.particles.typeid)
    log = getattr(f, "log", {}) or {}
    if "particles/position_f64" in log and "particles/theta_f64" in log:
        # Simulation frame [0, lx) x [0, ly); tilt = Lees-Edwards offset / ly.
        pos = numpy.asarray(log["particles/position_f64"], dtype=float).reshape(-1, 2)
        theta = numpy.asarray(log["particles/theta_f64"], dtype=float).reshape(-1)
    else:
        # Hoomd's centred box, moved to start at the origin (another periodic
        # image of the same particles: the copies below make up the rest).
        pos = numpy.asarray(f.particles.position, dtype=float)[:, :2] + [lx / 2, ly / 2]
        q = numpy.asarray(f.particles.orientation, dtype=float)
        theta = 2 * numpy.arctan2(q[:, 3], q[:, 0])
    # The rectangle [0, lx) x [0, ly) tiles the plane under the Lees-Edwards
    # translations (lx, 0) and (xy ly, ly), so it is drawn as the box and the
    # particles are clipped to it.
    offset = xy * ly

    colour_of = {}
    for t, name in enumerate(types):
        idx = numpy.flatnonzero(typeid == t)
        kind = name if name in ("big", "small") else "other"
        for i, c in zip(idx, hue_spread(kind, len(idx), seed=17 + t)):
            colour_of[i] = c

    polys, colours = [], []
    for i in range(len(typeid)):
        r, a = shapes[typeid[i]]
        x, y = pos[i]
        reach = a + r
        # Periodic copies of rods that stick out of the box.
        for sy in (-1, 0, 1):
            for sx in (-2, -1, 0, 1, 2):
                xs = x + sx * lx + sy * offset
                ys = y + sy * ly
                if xs + reach < 0 or xs - reach > lx or ys + reach < 0 or ys - reach > ly:
                    continue
                polys.append(outline(xs, ys, theta[i], r, a))
                colours.append(colour_of[i])

    area = sum(math.pi * shapes[t][0] ** 2 + 4 * shapes[t][0] * shapes[t][1] for t in typeid)
    width = 8.0
    fig, ax = plt.subplots(figsize=(width, width * ly / lx + 0.8), dpi=args.dpi)
    coll = PolyCollection(polys, facecolors=colours, edgecolors="k", linewidths=0.2)
    box = plt.Rectangle((0, 0), lx, ly, fill=False, edgecolor="k", linewidth=1.0)
    ax.add_collection(coll)
    ax.add_patch(box)
    coll.set_clip_path(box)
    pad = 0.02 * max(lx, ly)
    ax.set_xlim(-pad, lx + pad)
    ax.set_ylim(-pad, ly + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x / 2R_s")
    ax.set_ylabel("y / 2R_s")
    ax.set_title(f"{os.path.basename(path)} frame {k}: N = {len(typeid)}, "
                 f"phi = {area / (lx * ly):.4f}, box {lx:.4g} x {ly:.4g}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out)
    print(out)


if __name__ == "__main__":
    main()
