"""Cross-checks spheroshear GSD files against the reference gsd package.

Run with Debian's /usr/bin/python3 (python3-gsd). Used by tests/unit_gsd.cpp:

  check_gsd.py check FILE EXPECTED.json
      Opens FILE with gsd.hoomd over both the C file layer (gsd.fl) and the
      pure-Python one (gsd.pygsd) and compares every frame with EXPECTED.json.
  check_gsd.py write FILE SPEC.json
      Writes FILE with gsd.hoomd from SPEC.json so the C++ reader can be
      tested on a file it did not write.
  check_gsd.py write-no-box FILE
      Writes a hoomd-schema file whose only chunk is particles/N.

Exits 0 when everything matches, 1 with a message on the first mismatch;
a missing gsd module is an error too (the project's setup installs it).
"""

import json
import math
import sys

import gsd
import gsd.fl
import gsd.hoomd
import gsd.pygsd
import numpy


class Mismatch(Exception):
    pass


def expect(cond, what):
    if not cond:
        raise Mismatch(what)


def close(a, b, tol):
    a = numpy.asarray(a, dtype=numpy.float64)
    b = numpy.asarray(b, dtype=numpy.float64)
    return a.shape == b.shape and bool(numpy.all(numpy.abs(a - b) <= tol))


def check_shape(shape, radius, half_length, where):
    if half_length == 0:
        expect(shape.get('type') == 'Sphere', where + ': expected a Sphere')
        expect(shape['diameter'] == 2 * radius, where + ': diameter')
        return
    expect(shape.get('type') == 'Polygon', where + ': expected a Polygon')
    verts = shape['vertices']
    # OVITO refuses polygons with fewer than 3 vertices or non-2D vertices.
    expect(len(verts) >= 3, where + ': fewer than 3 vertices')
    expect(all(len(v) == 2 for v in verts), where + ': vertices must be 2D')
    area = 0.0
    for i in range(len(verts)):
        x0, y0 = verts[i]
        x1, y1 = verts[(i + 1) % len(verts)]
        area += x0 * y1 - x1 * y0
    expect(area > 0, where + ': vertices not counterclockwise')
    a = max(abs(v[0]) for v in verts)
    e = max(abs(v[1]) for v in verts)
    expect(a == half_length, where + ': half length %r != %r' % (a, half_length))
    rr = shape['rounding_radius']
    expect(rr > 0 and rr + e == radius,
           where + ': rounding radius %r + %r != %r' % (rr, e, radius))
    expect(e <= 1e-2 * radius, where + ': polygon too thick')


def check_frame(snap, exp, where, tol):
    expect(int(snap.configuration.step) == exp['step'], where + ': step')
    expect(int(snap.configuration.dimensions) == 2, where + ': dimensions')
    box = numpy.asarray(snap.configuration.box, dtype=numpy.float64)
    expect(close(box, exp['box'], 1e-6 * max(exp['box'][:2])),
           where + ': box %r != %r' % (list(box), exp['box']))
    n = exp['N']
    expect(int(snap.particles.N) == n, where + ': N')
    expect(list(snap.particles.types) == exp['types'], where + ': types')
    shapes = snap.particles.type_shapes
    expect(len(shapes) == len(exp['types']), where + ': type_shapes count')
    for t, s in enumerate(shapes):
        check_shape(s, exp['radius'][t], exp['half_length'][t],
                    where + ': type_shapes[%d]' % t)
    expect(list(map(int, snap.particles.typeid)) == exp['typeid'],
           where + ': typeid')
    pos = numpy.asarray(snap.particles.position, dtype=numpy.float64)
    expect(pos.shape == (n, 3), where + ': position shape')
    lx, ly, xy = box[0], box[1], box[3]
    for i in range(n):
        x, y, z = pos[i]
        # The schema's box test, on the stored float32 values.
        expect(-ly / 2 <= y < ly / 2, where + ': particle %d y outside' % i)
        expect(-lx / 2 + xy * y <= x < lx / 2 + xy * y,
               where + ': particle %d x outside the tilted box' % i)
        expect(z == 0, where + ': particle %d z != 0' % i)
    expect(close(pos, exp['position'], tol),
           where + ': position %r != %r' % (pos.tolist(), exp['position']))
    quat = numpy.asarray(snap.particles.orientation, dtype=numpy.float64)
    expect(close(quat, exp['orientation'], 1e-6), where + ': orientation')
    expect(close(snap.particles.diameter, exp['diameter'], 1e-6),
           where + ': diameter')
    for name, values in exp['log'].items():
        expect(name in snap.log, where + ': missing log/' + name)
        got = numpy.asarray(snap.log[name], dtype=numpy.float64).reshape(-1)
        want = numpy.asarray(values, dtype=numpy.float64).reshape(-1)
        expect(got.shape == want.shape and bool(numpy.all(got == want)),
               where + ': log/%s %r != %r' % (name, got.tolist(), values))


def open_all(path):
    """The same file through the C and the pure-Python file layers."""
    c_file = gsd.fl.open(name=path, mode='rb')
    py_file = gsd.pygsd.GSDFile(open(path, 'rb'))
    return [('gsd.fl', c_file), ('gsd.pygsd', py_file)]


def check(path, expected_path):
    with open(expected_path) as f:
        expected = json.load(f)
    frames = expected['frames']
    tol = expected.get('position_tolerance', 1e-5)
    for layer, handle in open_all(path):
        expect(handle.schema == 'hoomd', layer + ': schema ' + handle.schema)
        expect(tuple(handle.gsd_version) == (2, 0),
               layer + ': gsd_version %r' % (handle.gsd_version,))
        expect(tuple(handle.schema_version) == (1, 4),
               layer + ': schema_version %r' % (handle.schema_version,))
        traj = gsd.hoomd.HOOMDTrajectory(handle)
        expect(len(traj) == len(frames),
               layer + ': %d frames, expected %d' % (len(traj), len(frames)))
        for k, exp in enumerate(frames):
            check_frame(traj[k], exp, '%s frame %d' % (layer, k), tol)
        if expected.get('types_only_in_frame0', False):
            for k in range(1, len(frames)):
                for name in ('particles/types', 'particles/type_shapes',
                             'configuration/dimensions'):
                    expect(not handle.chunk_exists(frame=k, name=name),
                           '%s frame %d repeats %s' % (layer, k, name))
    with gsd.hoomd.open(path, 'rb') as traj:
        expect(len(traj) == len(frames), 'gsd.hoomd.open frame count')


def write(path, spec_path):
    with open(spec_path) as f:
        spec = json.load(f)
    with gsd.hoomd.open(path, 'wb') as traj:
        for fr in spec['frames']:
            s = gsd.hoomd.Snapshot()
            s.configuration.step = fr['step']
            s.configuration.dimensions = 2
            s.configuration.box = fr['box']
            s.particles.N = len(fr['position'])
            s.particles.types = spec['types']
            s.particles.type_shapes = spec['type_shapes']
            s.particles.typeid = fr['typeid']
            s.particles.position = fr['position']
            s.particles.orientation = fr['orientation']
            for name, values in fr.get('log', {}).items():
                s.log[name] = numpy.asarray(values, dtype=numpy.float64)
            traj.append(s)


def write_no_box(path):
    f = gsd.fl.open(name=path, mode='wb', application='check_gsd.py',
                    schema='hoomd', schema_version=[1, 4])
    f.write_chunk('particles/N', numpy.array([1], dtype=numpy.uint32))
    f.end_frame()
    f.close()


def main(argv):
    try:
        if len(argv) == 4 and argv[1] == 'check':
            check(argv[2], argv[3])
        elif len(argv) == 4 and argv[1] == 'write':
            write(argv[2], argv[3])
        elif len(argv) == 3 and argv[1] == 'write-no-box':
            write_no_box(argv[2])
        else:
            print(__doc__, file=sys.stderr)
            return 2
    except Mismatch as m:
        print('check_gsd.py: mismatch: %s' % m, file=sys.stderr)
        return 1
    print('check_gsd.py: ok (gsd %s)' % gsd.__version__)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
