#!/usr/bin/python3
"""Draws one frame of a spheroshear GSD file as spherocylinders, to scale.

  /usr/bin/python3 scripts/snapshot.py RUN_OR_GSD_FILE [--frame K] [--out PNG] [--dpi D] [--field]

A thin wrapper of scripts/render.py (which holds the drawing code, and also
renders every frame and animations): --frame picks the frame (default -1,
the last); --out names the PNG (default: the GSD file's name with the frame
number and .png). Exit code 2 for a frame that does not exist.
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import render  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("source", help="GSD file or run directory")
    p.add_argument("--frame", type=int, default=-1, help="frame index, -1 = last")
    p.add_argument("--out", help="output PNG")
    p.add_argument("--dpi", type=int, default=150, help="resolution (default 150)")
    p.add_argument("--field", action="store_true", help="overlay the local S2 field (render.py --field)")
    args = p.parse_args()
    try:
        path = render.gsd_path(args.source)
        k = render.resolve_index(path, args.frame, render.frame_count(path))
        out = args.out or f"{os.path.splitext(path)[0]}-frame{k}.png"
        render.snapshot(path, k, out, dpi=args.dpi, field=args.field, source=args.source)
    except render.Failure as e:
        print(f"snapshot.py: error: {e}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
