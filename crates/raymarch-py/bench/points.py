"""Points per second: raymarch against a numpy rewrite of fogleman/sdf.

The rewrite follows fogleman/sdf's own numpy code (sdf/d3.py, sdf/dn.py):
each shape is a closure over (N, 3) arrays, the length is
``np.linalg.norm(axis=1)``, booleans are ``np.minimum`` / ``np.maximum``
of the children's (N, 1) columns, ``orient`` is a rotation matrix applied
with ``np.dot``. fogleman/sdf is not on PyPI (the `sdf` there is another
package), so it is rewritten here rather than installed.

    python crates/raymarch-py/bench/points.py [--points N] [--repeat R]

Prints one line per shape: points/s of each and the ratio; the two sides
are also checked to agree (to 1e-5).
"""

import argparse
import os
import time

import numpy as np

import raymarch as rm

# fogleman/sdf, rewritten.

X, Y, Z = np.array((1, 0, 0)), np.array((0, 1, 0)), np.array((0, 0, 1))
ORIGIN = np.array((0, 0, 0))


def _norm_rows(a):
    return np.linalg.norm(a, axis=1)


def _unit(v):
    return v / np.linalg.norm(v)


class F:
    """fogleman's SDF3: a closure whose result is an (N, 1) column."""

    def __init__(self, f):
        self.f = f

    def __call__(self, p):
        return self.f(p).reshape((-1, 1))

    def __and__(self, other):
        return F(lambda p: np.maximum(self(p), other(p)))

    def __or__(self, other):
        return F(lambda p: np.minimum(self(p), other(p)))

    def __sub__(self, other):
        return F(lambda p: np.maximum(self(p), -other(p)))

    def rotate(self, vector, angle):
        x, y, z = _unit(vector)
        s, c = np.sin(angle), np.cos(angle)
        m = 1 - c
        matrix = np.array([
            [m * x * x + c, m * x * y + z * s, m * z * x - y * s],
            [m * x * y - z * s, m * y * y + c, m * y * z + x * s],
            [m * z * x + y * s, m * y * z - x * s, m * z * z + c],
        ]).T
        return F(lambda p: self(np.dot(p, matrix)))

    def orient(self, axis):
        a, b = _unit(Z.astype(float)), _unit(np.asarray(axis, float))
        d = np.dot(b, a)
        if d == 1:
            return self
        return self.rotate(_unit(np.cross(b, a)), np.arccos(d))


def f_sphere(radius=1, center=ORIGIN):
    return F(lambda p: _norm_rows(p - center) - radius)


def f_box(size=1, center=ORIGIN):
    half = np.array(size) / 2

    def f(p):
        q = np.abs(p - center) - half
        return _norm_rows(np.maximum(q, 0)) + np.minimum(np.amax(q, axis=1), 0)

    return F(f)


def f_cylinder(radius):
    return F(lambda p: _norm_rows(p[:, [0, 1]]) - radius)


def fogleman_csg():
    f = f_sphere(1) & f_box(1.5)
    c = f_cylinder(0.5)
    return f - (c.orient(X) | c.orient(Y) | c.orient(Z))


def raymarch_csg():
    f = rm.sphere(1) & rm.box(0.75)
    c = rm.infinite_cylinder(0.5)  # around Y
    return f - (c.rotate([0, 0, 1], 90) | c | c.rotate([1, 0, 0], 90))


def best(f, p, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f(p)
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    p = np.random.default_rng(0).uniform(-1.5, 1.5, (a.points, 3))
    p32 = p.astype(np.float32)
    cases = [
        ("sphere(1)", f_sphere(1), rm.sphere(1)),
        ("box(1.5)", f_box(1.5), rm.box(0.75)),
        ("README CSG", fogleman_csg(), raymarch_csg()),
    ]
    print(f"{a.points} points, best of {a.repeat}; {os.cpu_count()} cores; numpy {np.__version__}")
    print(f"{'shape':<12} {'fogleman/sdf (numpy)':>22} {'raymarch f64 in':>18} {'raymarch f32 in':>18} {'ratio':>8}")
    for name, f, r in cases:
        want = f(p).ravel()
        got = r(p)
        err = np.max(np.abs(got - want))
        assert err < 1e-5, (name, err)
        tf = best(f, p, a.repeat)
        tr = best(r, p, a.repeat)
        tr32 = best(r, p32, a.repeat)
        print(f"{name:<12} {a.points / tf / 1e6:>17.2f} M/s {a.points / tr / 1e6:>13.1f} M/s "
              f"{a.points / tr32 / 1e6:>13.1f} M/s {tf / tr:>7.0f}x")


if __name__ == "__main__":
    main()
