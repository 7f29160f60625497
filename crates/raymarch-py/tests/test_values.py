"""Shapes are values: immutable, printed as their JSON, equal when their
JSON is, picklable, and they survive a trip through a scene file."""

import json
import pickle

import numpy as np
import pytest

import raymarch as rm


def example():
    f = rm.sphere(1) & rm.box(0.75)
    c = rm.infinite_cylinder(0.5)
    f -= c | c.rotate([1, 0, 0], 90) | c.rotate([0, 0, 1], 90)
    return rm.union(f.translate([0, 1, 0]).material("red"), rm.torus(1, 0.25).twist(0.5), k=0.25,
                    blend="cubic").repeat([6, 0, 6], count=[2, 1, 2])


def test_repr_is_the_scene_json():
    s = rm.sphere(1).translate([0, 1, 0])
    assert repr(s) == '{"sphere": {"radius": 1}, "translate": [0, 1, 0]}'
    assert json.loads(repr(example())) == example().to_dict()


def test_equal_when_the_json_is():
    assert rm.sphere(1) == rm.sphere(1.0) == rm.Shape({"sphere": {"radius": 1}})
    assert hash(rm.sphere(1)) == hash(rm.Shape({"sphere": {"radius": 1}}))
    assert rm.sphere(1) != rm.sphere(2)
    assert len({rm.sphere(1), rm.sphere(1), rm.box(1)}) == 2


def test_immutable():
    s = rm.sphere(1)
    with pytest.raises(AttributeError):
        s.radius = 2
    t = s.translate([1, 0, 0])
    assert s == rm.sphere(1) and t != s
    d = s.to_dict()
    d["sphere"]["radius"] = 5
    assert s == rm.sphere(1)


def test_pickle_round_trip():
    s = example()
    t = pickle.loads(pickle.dumps(s))
    assert t == s
    p = np.random.default_rng(1).uniform(-3, 3, (200, 3))
    assert np.array_equal(t(p), s(p))


def test_shape_to_scene_file_to_load_to_shape(tmp_path):
    s = example()
    scene = rm.Scene(s, materials={"red": {"color": [0.8, 0.1, 0.1]}})
    path = tmp_path / "x.json"
    scene.save(path)
    back = rm.load(path)
    assert back.root == s
    assert back == scene
    assert rm.Shape(json.loads(s.json())) == s


def test_chained_transforms_keep_their_order():
    # translate then rotate: the rotation turns the translated shape.
    s = rm.sphere(0.5).translate([2, 0, 0]).rotate([0, 0, 1], 90)
    assert s.to_dict() == {"union": [{"sphere": {"radius": 0.5}, "translate": [2.0, 0.0, 0.0]}],
                           "rotate": {"axis": [0, 0, 1], "degrees": 90}}
    assert abs(s(np.array([[0.0, 2.0, 0.0]]))[0] + 0.5) < 1e-5
    # rotate then translate fits one node.
    assert list(rm.sphere(1).rotate([0, 1, 0], 30).translate(1).to_dict()) == ["sphere", "rotate", "translate"]


def test_operators_flatten_into_n_ary_nodes():
    a, b, c = rm.sphere(1), rm.box(1), rm.torus(1, 0.25)
    assert (a | b | c).to_dict() == {"union": [a.to_dict(), b.to_dict(), c.to_dict()]}
    assert (a & b & c).to_dict() == {"intersect": [a.to_dict(), b.to_dict(), c.to_dict()]}
    assert (a - b - c).to_dict() == {"subtract": [a.to_dict(), b.to_dict(), c.to_dict()]}
    # a - (b - c) is not a - b - c
    assert (a - (b - c)).to_dict() == {"subtract": [a.to_dict(), (b - c).to_dict()]}


def test_info_mirrors_raymarch_info():
    assert rm.sphere(1).exact and rm.sphere(1).lipschitz == 1.0
    assert not rm.ellipsoid([1, 2, 3]).exact
    assert not rm.sphere(1).scale([1, 2, 1]).exact
    lo, hi = rm.sphere(1).translate([1, 0, 0]).bounds()
    assert np.allclose(lo, [0, -1, -1]) and np.allclose(hi, [2, 1, 1])
    lo, hi = rm.plane().bounds()
    assert np.isinf(lo[0]) and np.isinf(hi[0])


def test_help_is_useful():
    assert "radius" in rm.sphere.__doc__
    assert "Shape" in repr(rm.Shape) and rm.Shape.__doc__
    import inspect
    assert list(inspect.signature(rm.sphere).parameters) == ["radius"]


def test_a_mesh_shape_travels_to_another_working_directory(repo, tmp_path, monkeypatch):
    monkeypatch.chdir(repo / "scenes")
    s = rm.mesh("models/spot.obj")
    p = np.random.default_rng(2).uniform(-1, 1, (100, 3))
    want = s(p)
    monkeypatch.chdir(tmp_path)
    t = pickle.loads(pickle.dumps(s.translate([0, 0, 0])))
    assert np.array_equal(t(p), want)


def test_a_mesh_shape_takes_its_shading(repo, monkeypatch):
    monkeypatch.chdir(repo / "scenes")
    flat, smooth = rm.mesh("models/spot.obj", shading="flat"), rm.mesh("models/spot.obj", shading="smooth")
    assert json.loads(smooth.json())["mesh"]["shading"] == "smooth"
    assert "shading" not in json.loads(rm.mesh("models/spot.obj").json())["mesh"]
    # Shading changes the normals only: the distances are the triangles'.
    p = np.random.default_rng(3).uniform(-1, 1, (200, 3))
    assert np.array_equal(flat(p), smooth(p))
    with pytest.raises(ValueError, match="shading"):
        rm.mesh("models/spot.obj", shading="glossy")


def test_a_deep_chain_of_smooth_unions_compiles():
    # 100 nested binary smooth unions: 300 JSON levels (the node used to go
    # through serde_json's Value, which stops at 128).
    k, centres = 0.01, [np.array([0.5 * i, 0.2 * (i % 3), 0.0]) for i in range(100)]
    s = rm.sphere(0.1).translate(centres[0].tolist())
    for c in centres[1:]:
        s = rm.union(s, rm.sphere(0.1).translate(c.tolist()), k=k)
    assert s.json().count("smooth_union") == 99
    p = np.random.default_rng(4).uniform([-0.5, -0.5, -0.5], [50.0, 0.9, 0.5], (500, 3))
    # The chain folded left in float64 with the quadratic smooth minimum
    # (docs/scene-format.md: children within 4k blend; k below the minimum at equality).
    want = np.linalg.norm(p - centres[0], axis=1) - 0.1
    for c in centres[1:]:
        d = np.linalg.norm(p - c, axis=1) - 0.1
        h = 1 - np.minimum(np.abs(want - d) / (4 * k), 1)
        want = np.minimum(want, d) - h * h * k
    assert np.allclose(s(p), want, rtol=0, atol=1e-4)
