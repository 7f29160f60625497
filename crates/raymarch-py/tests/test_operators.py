"""Operators against their definitions: booleans, smooth blends (iq's
normalized polynomial smooth minimum), transforms and domain operators,
written here in numpy from the definitions in docs/scene-format.md."""

import numpy as np
import pytest

import raymarch as rm

P = np.random.default_rng(3).uniform(-2.5, 2.5, (3000, 3)).astype(np.float32)
P64 = P.astype(np.float64)
A = rm.sphere(1.0).translate([0.5, 0, 0])
B = rm.box([0.75, 0.5, 1.0]).translate([-0.25, 0.25, 0])
a, b = A(P).astype(np.float64), B(P).astype(np.float64)
TOL = 1e-6 * (1 + np.linalg.norm(P64, axis=1))


def close(got, want, tol=TOL):
    err = np.abs(got - want)
    i = np.argmax(err - tol)
    assert np.all(err <= tol), f"at {P[i]}: got {got[i]}, want {want[i]}"


def test_hard_booleans():
    close((A | B)(P), np.minimum(a, b))
    close((A & B)(P), np.maximum(a, b))
    close((A - B)(P), np.maximum(a, -b))
    close(rm.xor(A, B)(P), np.maximum(np.minimum(a, b), -np.maximum(a, b)))


# iq's normalized smooth minimum: k is the most the result lies below
# min(x, y), reached where x == y; the blend reaches |x - y| < 4k
# (quadratic) or 6k (cubic).
def smin_quadratic(x, y, k):
    h = 1 - np.minimum(np.abs(x - y) / (4 * k), 1)
    return np.minimum(x, y) - h * h * k


def smin_cubic(x, y, k):
    h = 1 - np.minimum(np.abs(x - y) / (6 * k), 1)
    return np.minimum(x, y) - h ** 3 * k


@pytest.mark.parametrize("blend,smin", [(None, smin_quadratic), ("cubic", smin_cubic)])
def test_smooth_booleans(blend, smin):
    k = 0.5
    close(rm.union(A, B, k=k, blend=blend)(P), smin(a, b, k))
    close(rm.intersect(A, B, k=k, blend=blend)(P), -smin(-a, -b, k))
    close(rm.subtract(A, B, k=k, blend=blend)(P), -smin(-a, b, k))


def test_smooth_union_of_three_is_order_independent():
    C = rm.torus(1, 0.25)
    u1 = rm.union(A, B, C, k=0.3)(P)
    u2 = rm.union(C, A, B, k=0.3)(P)
    assert np.array_equal(u1, u2)


def rot(axis, deg):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    t = np.radians(deg)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def test_transforms():
    s = rm.box([1.0, 0.5, 0.25])
    box = lambda q: rm.box([1.0, 0.5, 0.25])(q.astype(np.float32)).astype(np.float64)
    close(s.translate([1, 2, 3])(P), box(P64 - [1, 2, 3]))
    R = rot([1, 2, 3], 40)
    close(s.rotate([1, 2, 3], 40)(P), box(P64 @ R), TOL * 4)
    close(s.rotate(euler=[0, 90, 0])(P), box(P64 @ rot([0, 1, 0], 90)), TOL * 4)
    close(s.scale(2)(P), 2 * box(P64 / 2), TOL * 4)
    close(s.scale([2, 1, 1])(P), box(P64 / [2, 1, 1]) * 1, TOL * 4)  # divided by the smallest factor, 1
    close(s.round(0.25)(P), box(P64) - 0.25)
    close(s.onion(0.125)(P), np.abs(box(P64)) - 0.125)


def test_domain_operators():
    sph = lambda q: np.linalg.norm(q, axis=1) - 0.5
    s = rm.sphere(0.5)
    close(s.translate([1, 0, 0]).mirror("x")(P), sph(np.abs(P64) * [1, 0, 0] + P64 * [0, 1, 1] - [1, 0, 0]))
    q = P64 - 2 * np.round(P64 / 2) * [1, 0, 1]
    close(s.repeat([2, 0, 2])(P), sph(q))
    idx = np.clip(np.round(P64 / 2), -1, 1) * [1, 0, 0]
    close(s.repeat([2, 0, 0], count=[3, 1, 1])(P), sph(P64 - 2 * idx))
    e = np.array([0.5, 0.25, 0.0])
    qq = np.abs(P64) - e
    w = np.minimum(qq.max(axis=1), 0)
    close(s.elongate(e)(P), sph(np.maximum(qq, 0)) + w)


@pytest.mark.parametrize("op", ["twist", "bend"])
def test_twist_and_bend_follow_their_definitions(op):
    # twist: the child at p turned about Y by rate * y; bend: about Z by
    # rate * x; the value divided by one constant, the warp's Lipschitz
    # bound (> 1). Checked near the axis, where no radial clamp applies.
    s = rm.box([0.5, 1.0, 0.25])
    k = 0.5
    w = getattr(s, op)(k)
    p = np.random.default_rng(5).uniform(-1.5, 1.5, (2000, 3))
    if op == "twist":
        p[:, [0, 2]] *= 0.2
        x, y, z = p.T
        c, sn = np.cos(k * y), np.sin(k * y)
        q = np.stack([c * x - sn * z, y, sn * x + c * z], axis=1)
    else:
        p[:, [0, 1]] *= 0.2
        x, y, z = p.T
        c, sn = np.cos(k * x), np.sin(k * x)
        q = np.stack([c * x - sn * y, sn * x + c * y, z], axis=1)
    p32 = p.astype(np.float32)
    inner = s(q.astype(np.float32)).astype(np.float64)
    got = w(p32).astype(np.float64)
    big = np.abs(got) > 0.05
    lip = np.median(inner[big] / got[big])
    assert 1 < lip < 1 + k * 2
    assert np.all(np.abs(got * lip - inner) <= 1e-5 * (1 + np.abs(inner)))


def test_material_changes_no_distance():
    close(A.material("x")(P), a)


def test_gradient():
    g = rm.sphere(1.0).gradient(P)
    n = P64 / np.linalg.norm(P64, axis=1, keepdims=True)
    assert g.shape == (len(P), 3)
    assert np.max(np.abs(g - n)) < 2e-3
