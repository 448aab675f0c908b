#!/usr/bin/env python3
"""Writes a small valid checkpoint (format of host/io/checkpoint.cpp, version 1)
for the fuzz_checkpoint seed corpus: 3 particles, a list reference, an
embedded scene. Usage: make_checkpoint_seed.py OUT"""
import struct
import sys
import zlib

SCENE = b"[system]\nn = 4\npacking_fraction = 0.5\n"


def main(out):
    n = 3
    body = bytearray(b"SPHSHCK1" + struct.pack("<I", 1))

    def section(name, code, fmt, values):
        body.extend(struct.pack("<I", len(name)) + name.encode() + struct.pack("<IQ", code, len(values)))
        body.extend(struct.pack("<%d%s" % (len(values), fmt), *values))

    section("scene_toml", 1, "B", list(SCENE))
    section("step", 3, "q", [120])
    for name, v in [("time", 2.4), ("strain_total", 0.0048), ("strain_offset", 0.0048),
                    ("lx", 4.5), ("ly", 4.5)]:
        section(name, 4, "d", [v])
    section("n_particles", 3, "q", [n])
    for name in ["x", "y", "theta", "ux", "uy", "radius", "half_length"]:
        section(name, 4, "d", [0.5 + i for i in range(n)])
    section("type_id", 2, "i", [0, 1, 0])
    for name, v in [("crossing_events", 0), ("neighbor_rebuilds", 2), ("samples_written", 3),
                    ("frames_written", 1), ("ref_valid", 1), ("ref_pending", 0), ("ref_step", 100)]:
        section(name, 3, "q", [v])
    for name in ["ref_x", "ref_y", "ref_ux", "ref_uy"]:
        section(name, 4, "d", [0.25 * i for i in range(n)])
    section("analysis_state", 1, "B", list(b"{}"))
    body.extend(struct.pack("<I", zlib.crc32(bytes(body)) & 0xFFFFFFFF))
    with open(out, "wb") as f:
        f.write(body)


if __name__ == "__main__":
    main(sys.argv[1])
