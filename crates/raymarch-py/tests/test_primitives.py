"""Every primitive against its formula, written here in numpy (float64),
at random points: within 1e-6 (1 + |p|).

The formulas are iq's (iquilezles.org/articles/distfunctions), in the
conventions of docs/scene-format.md; the points are float32 values, so
both sides see the same inputs, and the parameters are exact in float32.
"""

import numpy as np
import pytest

import raymarch as rm


def length(v):
    return np.sqrt(np.sum(v * v, axis=-1))


def vec2(a, b):
    return np.stack([a, b], axis=-1)


def vec3(a, b, c):
    return np.stack([a, b, c], axis=-1)


def sd_box(p, b):
    q = np.abs(p) - b
    return length(np.maximum(q, 0)) + np.minimum(q.max(axis=-1), 0)


def extrude(d, z, h):
    w = vec2(d, np.abs(z) - h)
    return np.minimum(np.maximum(w[..., 0], w[..., 1]), 0) + length(np.maximum(w, 0))


def plane(p, normal, offset):
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    return p @ n - offset


def sphere(p, radius):
    return length(p) - radius


def box(p, half_size):
    return sd_box(p, np.asarray(half_size))


def round_box(p, half_size, radius):
    q = np.abs(p) - np.asarray(half_size) + radius
    return length(np.maximum(q, 0)) + np.minimum(q.max(axis=-1), 0) - radius


def box_frame(p, half_size, thickness):
    p = np.abs(p) - np.asarray(half_size)
    e = thickness
    q = np.abs(p + e) - e
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    qx, qy, qz = q[:, 0], q[:, 1], q[:, 2]

    def side(v):
        return length(np.maximum(v, 0)) + np.minimum(v.max(axis=-1), 0)

    return np.minimum(np.minimum(side(vec3(x, qy, qz)), side(vec3(qx, y, qz))), side(vec3(qx, qy, z)))


def torus(p, major, minor):
    return length(vec2(length(p[:, [0, 2]]) - major, p[:, 1])) - minor


def capped_torus(p, major, minor, angle):
    a = np.radians(angle)
    sx, sy = np.sin(a), np.cos(a)
    x, y, z = np.abs(p[:, 0]), p[:, 1], p[:, 2]
    end = length(vec3(x - sx * major, y - sy * major, z))
    ring = length(vec2(length(vec2(x, y)) - major, z))
    return np.where(sy * x > sx * y, end, ring) - minor


def link(p, half_length, major, minor):
    qy = np.maximum(np.abs(p[:, 1]) - half_length, 0)
    return length(vec2(length(vec2(p[:, 0], qy)) - major, p[:, 2])) - minor


def cylinder(p, radius, half_height):
    d = np.abs(vec2(length(p[:, [0, 2]]), p[:, 1])) - [radius, half_height]
    return np.minimum(np.maximum(d[:, 0], d[:, 1]), 0) + length(np.maximum(d, 0))


def infinite_cylinder(p, radius):
    return length(p[:, [0, 2]]) - radius


def capsule(p, a, b, radius):
    a, b = np.asarray(a, float), np.asarray(b, float)
    pa, ba = p - a, b - a
    h = np.clip(pa @ ba / (ba @ ba), 0, 1)
    return length(pa - h[:, None] * ba) - radius


def capped_cone(p, half_height, bottom_radius, top_radius):
    h, r1, r2 = half_height, bottom_radius, top_radius
    q = vec2(length(p[:, [0, 2]]), p[:, 1])
    k1 = np.array([r2, h])
    k2 = np.array([r2 - r1, 2 * h])
    ca = vec2(q[:, 0] - np.minimum(q[:, 0], np.where(q[:, 1] < 0, r1, r2)), np.abs(q[:, 1]) - h)
    t = np.clip((k1 - q) @ k2 / (k2 @ k2), 0, 1)
    cb = q - k1 + t[:, None] * k2
    s = np.where((cb[:, 0] < 0) & (ca[:, 1] < 0), -1.0, 1.0)
    return s * np.sqrt(np.minimum(np.sum(ca * ca, -1), np.sum(cb * cb, -1)))


def round_cone(p, bottom_radius, top_radius, height):
    r1, r2, h = bottom_radius, top_radius, height
    b = (r1 - r2) / h
    a = np.sqrt(1 - b * b)
    q = vec2(length(p[:, [0, 2]]), p[:, 1])
    k = q @ np.array([-b, a])
    return np.where(k < 0, length(q) - r1,
                    np.where(k > a * h, length(q - [0, h]) - r2, q @ np.array([a, b]) - r1))


def pyramid(p, height, base):
    p = p / base
    h = height / base
    m2 = h * h + 0.25
    px, py, pz = np.abs(p[:, 0]), p[:, 1], np.abs(p[:, 2])
    px, pz = np.maximum(px, pz), np.minimum(px, pz)
    px, pz = px - 0.5, pz - 0.5
    qx, qy, qz = pz, h * py - 0.5 * px, h * px + 0.5 * py
    s = np.maximum(-qx, 0)
    t = np.clip((qy - 0.5 * pz) / (m2 + 0.25), 0, 1)
    a = m2 * (qx + s) ** 2 + qy * qy
    b = m2 * (qx + 0.5 * t) ** 2 + (qy - m2 * t) ** 2
    d2 = np.where(np.minimum(qy, -qx * m2 - qy * 0.5) > 0, 0, np.minimum(a, b))
    sides = np.maximum(np.sqrt((d2 + qz * qz) / m2) * np.sign(np.maximum(qz, -py)), -py)
    below = length(vec3(np.maximum(px, 0), py, np.maximum(pz, 0)))
    return np.where(py < 0, below, sides) * base


def octahedron(p, size):
    s = size
    p = np.abs(p)
    m = p.sum(axis=1) - s
    q = np.where((3 * p[:, 0] < m)[:, None], p,
                 np.where((3 * p[:, 1] < m)[:, None], p[:, [1, 2, 0]], p[:, [2, 0, 1]]))
    k = np.clip(0.5 * (q[:, 2] - q[:, 1] + s), 0, s)
    near = length(vec3(q[:, 0], q[:, 1] - s + k, q[:, 2] - k))
    inside = (3 * p[:, 0] >= m) & (3 * p[:, 1] >= m) & (3 * p[:, 2] >= m)
    return np.where(inside, m / np.sqrt(3), near)


def hex_prism(p, radius, half_length):
    kx, ky, kz = -np.sqrt(3) / 2, 0.5, 1 / np.sqrt(3)
    p = np.abs(p)
    xy = p[:, :2]
    dot = np.minimum(xy @ np.array([kx, ky]), 0)
    xy = xy - 2 * dot[:, None] * np.array([kx, ky])
    r = radius
    dx = length(xy - vec2(np.clip(xy[:, 0], -kz * r, kz * r), np.full(len(p), r))) * np.sign(xy[:, 1] - r)
    return extrude(dx, p[:, 2], half_length)


def tri_prism(p, half_side, half_length):
    k = np.sqrt(3)
    r = half_side
    qx, qy = np.abs(p[:, 0]) - r, p[:, 1] + r / k
    fold = qx + k * qy > 0
    qx, qy = np.where(fold, (qx - k * qy) / 2, qx), np.where(fold, (-k * qx - qy) / 2, qy)
    qx = qx - np.clip(qx, -2 * r, 0)
    return extrude(-length(vec2(qx, qy)) * np.sign(qy), p[:, 2], half_length)


def ellipsoid(p, radii):
    r = np.asarray(radii, float)
    return np.maximum((length(p / r) - 1) * r.min(), sd_box(p, r))


def _edge2(ba, pa):
    t = np.clip(pa @ ba / (ba @ ba), 0, 1)
    d = t[:, None] * ba - pa
    return np.sum(d * d, -1)


def _planar(p, corners):
    corners = [np.asarray(c, float) for c in corners]
    n = len(corners)
    nor = np.cross(corners[1] - corners[0], corners[0] - corners[-1])
    signs = 0
    edges = []
    for i in range(n):
        a, b = corners[i], corners[(i + 1) % n]
        ba, pa = b - a, p - a
        signs = signs + np.sign(pa @ np.cross(ba, nor))
        edges.append(_edge2(ba, pa))
    outside = signs < n - 1
    face = np.abs((p - corners[0]) @ nor) / np.linalg.norm(nor)
    return np.where(outside, np.sqrt(np.min(edges, axis=0)), face)


def triangle(p, a, b, c):
    return _planar(p, [a, b, c])


def quad(p, a, b, c, d):
    return _planar(p, [a, b, c, d])


def cut_sphere(p, radius, cut):
    r, h = radius, -cut
    w = np.sqrt(r * r - h * h)
    qx, qy = length(p[:, [0, 2]]), -p[:, 1]
    s = np.maximum((h - r) * qx * qx + w * w * (h + r - 2 * qy), h * qx - w * qy)
    return np.where(s < 0, length(vec2(qx, qy)) - r,
                    np.where(qx < w, h - qy, length(vec2(qx - w, qy - h))))


def vesica(p, a, b, width):
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = (a + b) / 2
    l = np.linalg.norm(b - a)
    v = (b - a) / l
    y = (p - c) @ v
    qx, qy = length(p - c - y[:, None] * v), np.abs(y)
    r = l / 2
    d = 0.5 * (r * r - width * width) / width
    return np.where(r * qx < d * (qy - r), length(vec2(qx, qy - r)), length(vec2(qx + d, qy)) - (d + width))


# (function name, keyword parameters); a second row where a parameter
# changes a branch of the formula.
CASES = [
    ("plane", dict(normal=[1.0, 2.0, 2.0], offset=0.25)),
    ("sphere", dict(radius=1.25)),
    ("box", dict(half_size=[1.0, 0.5, 0.75])),
    ("round_box", dict(half_size=[1.0, 0.5, 0.75], radius=0.25)),
    ("box_frame", dict(half_size=[1.0, 0.75, 0.5], thickness=0.125)),
    ("torus", dict(major=1.0, minor=0.25)),
    ("capped_torus", dict(major=1.0, minor=0.25, angle=120.0)),
    ("capped_torus", dict(major=1.0, minor=0.25, angle=30.0)),
    ("link", dict(half_length=0.5, major=0.75, minor=0.25)),
    ("cylinder", dict(radius=0.75, half_height=1.0)),
    ("infinite_cylinder", dict(radius=0.5)),
    ("capsule", dict(a=[-1.0, 0.0, 0.5], b=[1.0, 0.5, 0.0], radius=0.25)),
    ("capped_cone", dict(half_height=1.0, bottom_radius=1.0, top_radius=0.25)),
    ("round_cone", dict(bottom_radius=0.75, top_radius=0.25, height=1.5)),
    ("pyramid", dict(height=1.5, base=1.0)),
    ("pyramid", dict(height=1.5, base=2.0)),
    ("octahedron", dict(size=1.25)),
    ("hex_prism", dict(radius=0.75, half_length=1.0)),
    ("tri_prism", dict(half_side=0.75, half_length=1.0)),
    ("ellipsoid", dict(radii=[1.5, 0.75, 1.0])),
    ("triangle", dict(a=[-1.0, 0.0, 0.0], b=[1.0, 0.25, 0.0], c=[0.0, 1.0, 0.5])),
    ("quad", dict(a=[-1.0, 0.0, -1.0], b=[1.0, 0.0, -1.0], c=[1.0, 0.0, 1.0], d=[-1.0, 0.0, 1.0])),
    ("cut_sphere", dict(radius=1.0, cut=0.5)),
    ("cut_sphere", dict(radius=1.0, cut=-0.5)),
    ("vesica", dict(a=[0.0, -1.0, 0.0], b=[0.5, 1.0, 0.25], width=0.375)),
]


def points(n=4000, seed=7):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-2.5, 2.5, size=(n, 3))
    p[: n // 4] *= 0.4  # more near the origin, inside most shapes
    return p.astype(np.float32)


@pytest.mark.parametrize("name,params", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_primitive_matches_its_formula(name, params):
    p = points()
    shape = getattr(rm, name)(**params)
    got = shape(p)
    assert got.dtype == np.float32 and got.shape == (len(p),)
    want = globals()[name](p.astype(np.float64), **params)
    err = np.abs(got - want)
    tol = 1e-6 * (1 + np.linalg.norm(p, axis=1))
    worst = np.argmax(err - tol)
    assert np.all(err <= tol), f"{name} at {p[worst]}: got {got[worst]}, formula {want[worst]}"


def test_every_primitive_of_the_scene_format_is_tested():
    assert sorted(set(c[0] for c in CASES)) == sorted(rm._raymarch.shape_keys())


def test_every_primitive_function_takes_the_scene_formats_keywords():
    import inspect

    schema = rm.schema()
    defs = schema.get("$defs") or schema.get("definitions")
    node = defs["Node"]["properties"]
    for key in rm._raymarch.shape_keys():
        ref = node[key]
        ref = ref.get("$ref") or next(x["$ref"] for x in ref.get("anyOf", ref.get("oneOf", [])) if "$ref" in x)
        props = defs[ref.split("/")[-1]]["properties"]
        params = inspect.signature(getattr(rm, key)).parameters
        assert sorted(params) == sorted(props), key
        assert getattr(rm, key).__doc__, key


def test_float64_and_float32_points_agree():
    p = points(100)
    s = rm.torus(1.0, 0.25)
    assert np.array_equal(s(p), s(p.astype(np.float64)))
