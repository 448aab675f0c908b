#!/usr/bin/env python3
"""Writes the hand-made fuzz_gsd regression inputs: GSD files that made the
reader of host/io/gsd.cpp misbehave before it validated them (see
tests/fuzz/README.md). Usage: make_gsd_regressions.py OUTDIR"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from make_gsd_seeds import build, chunk, frame, strings  # noqa: E402

SPHERE = json.dumps({"type": "Sphere", "diameter": 1.0})


def main(out):
    os.makedirs(out, exist_ok=True)
    files = {
        # particles/types with 0 rows, type_shapes with one: shapes were
        # parsed into a vector sized by the types (heap overflow).
        "types_empty_shapes_one.gsd": frame(0) + [
            (0, "particles/types", 5, 0, 0, b""),
            strings(0, "particles/type_shapes", [SPHERE])],
        # particles/types of 2^62 rows of width 0: 0 bytes fit in any file,
        # and splitting them into strings ran until memory ran out.
        "types_rows_without_width.gsd": frame(0) + [
            (0, "particles/types", 5, 1 << 62, 0, b""),
            strings(0, "particles/type_shapes", [SPHERE])],
        # particles/N = 2^32 - 1 with 3 positions: four arrays of N doubles
        # were allocated (128 GiB) before the position chunk was checked.
        "n_huge.gsd": [c for c in frame(0) if c[1] != "particles/N"] + [
            chunk(0, "particles/N", "u32", 1, 1, [0xFFFFFFFF]),
            strings(0, "particles/types", ["A"]),
            strings(0, "particles/type_shapes", [SPHERE])],
        # NaN and infinite coordinates were accepted.
        "position_nan.gsd": [c for c in frame(0) if c[1] != "particles/position"] + [
            chunk(0, "particles/position", "f32", 3, 3, [0, 0, 0, float("nan"), 0, 0, 1, 1, 0]),
            strings(0, "particles/types", ["A"]),
            strings(0, "particles/type_shapes", [SPHERE])],
        "box_f64_infinite.gsd": frame(0) + [
            chunk(0, "log/configuration/box_f64", "f64", 3, 1, [float("inf"), 4.0, 0.0]),
            strings(0, "particles/types", ["A"]),
            strings(0, "particles/type_shapes", [SPHERE])],
        # Finite, but wrapping it into the box overflows to NaN.
        "position_f64_far_outside.gsd": frame(0) + [
            chunk(0, "log/configuration/box_f64", "f64", 3, 1, [6.0, 1.0, 1e300]),
            chunk(0, "log/particles/position_f64", "f64", 3, 2, [0, 1e300, 1, 1, 2, 2]),
            strings(0, "particles/types", ["A"]),
            strings(0, "particles/type_shapes", [SPHERE])],
    }
    for name, chunks in files.items():
        with open(os.path.join(out, name), "wb") as f:
            f.write(build(chunks))
    # A torn last frame: the file ends inside the last chunk's data.
    whole = build(frame(0) + [strings(0, "particles/types", ["A"]),
                              strings(0, "particles/type_shapes", [SPHERE])] + frame(1))
    with open(os.path.join(out, "torn_last_frame.gsd"), "wb") as f:
        f.write(whole[:-5])


if __name__ == "__main__":
    main(sys.argv[1])
