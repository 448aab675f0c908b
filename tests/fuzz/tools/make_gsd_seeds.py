#!/usr/bin/env python3
"""Writes small hoomd-schema GSD files "from elsewhere" for the fuzz_gsd seed
corpus: float32-only chunks as other writers store them, one with frames
that take chunks from frame 0, one with log scalars and per-particle logs.
Written from the GSD 2.0 file layer description (header, name list, index,
data), without the gsd package. Usage: make_gsd_seeds.py OUTDIR"""
import json
import os
import struct
import sys

TYPES = {"u8": 1, "u32": 3, "u64": 4, "i8": 5, "f32": 9, "f64": 10}
FMT = {"u8": "B", "u32": "I", "u64": "Q", "i8": "b", "f32": "f", "f64": "d"}


def chunk(frame, name, t, n, m, values):
    return (frame, name, TYPES[t], n, m, struct.pack("<%d%s" % (len(values), FMT[t]), *values))


def strings(frame, name, rows):
    w = max(len(r) for r in rows) + 1
    data = b"".join(r.encode() + b"\0" * (w - len(r)) for r in rows)
    return (frame, name, TYPES["i8"], len(rows), w, data)


def build(chunks):
    names = []
    for c in chunks:
        if c[1] not in names:
            names.append(c[1])
    entries = sorted(chunks, key=lambda c: (c[0], names.index(c[1])))
    nl = b"".join(n.encode() + b"\0" for n in names) + b"\0"
    nl += b"\0" * (-len(nl) % 64)
    frames = max(c[0] for c in chunks) + 1
    alloc = max(len(entries), frames) + 1
    ix_at = 256 + len(nl)
    data_at = ix_at + 32 * alloc
    header = struct.pack("<QQQQQII", 0x65DF65DF65DF65DF, ix_at, alloc, 256, len(nl) // 64,
                         (1 << 16) | 4, 2 << 16)
    header += b"elsewhere".ljust(64, b"\0") + b"hoomd".ljust(64, b"\0")
    header = header.ljust(256, b"\0")
    index, data = b"", b""
    for frame, name, t, n, m, payload in entries:
        index += struct.pack("<QQqIHBB", frame, n, data_at + len(data), m, names.index(name), t, 0)
        data += payload
    index = index.ljust(32 * alloc, b"\0")
    return header + nl + index + data


def frame(k, n=3):
    pos = []
    for i in range(n):
        pos += [-2.0 + 1.3 * i + 0.1 * k, -1.0 + 0.7 * i, 0.0]
    return [
        chunk(k, "configuration/step", "u64", 1, 1, [100 * k]),
        chunk(k, "configuration/box", "f32", 6, 1, [6.0, 4.0, 1.0, 0.1 * k, 0.0, 0.0]),
        chunk(k, "particles/N", "u32", 1, 1, [n]),
        chunk(k, "particles/position", "f32", n, 3, pos),
    ]


def main(out):
    os.makedirs(out, exist_ok=True)
    rod = json.dumps({"type": "Polygon", "rounding_radius": 0.5, "vertices": [[-1.0, 0.0], [1.0, 0.0]]})
    disk = json.dumps({"type": "Sphere", "diameter": 1.4})
    base = frame(0) + [
        chunk(0, "configuration/dimensions", "u8", 1, 1, [2]),
        strings(0, "particles/types", ["A", "B"]),
        strings(0, "particles/type_shapes", [rod, disk]),
        chunk(0, "particles/typeid", "u32", 3, 1, [0, 1, 0]),
        chunk(0, "particles/orientation", "f32", 3, 4, [1, 0, 0, 0, 0.8, 0, 0, 0.6, 0, 0, 0, 1]),
    ]
    with open(os.path.join(out, "elsewhere_float32.gsd"), "wb") as f:
        f.write(build(base + frame(1) + frame(2)))
    logs = base + [
        chunk(0, "log/energy", "f64", 1, 1, [-1.5]),
        chunk(0, "log/particles/force", "f64", 3, 2, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]),
        chunk(0, "log/particles/contacts", "f32", 3, 1, [1, 0, 2]),
    ]
    with open(os.path.join(out, "elsewhere_logs.gsd"), "wb") as f:
        f.write(build(logs + frame(1) + [chunk(1, "log/energy", "f64", 1, 1, [-1.25])]))


if __name__ == "__main__":
    main(sys.argv[1])
