"""Bad input raises ValueError with the loader's message and the path;
the interpreter never crashes."""

import json

import numpy as np
import pytest

import raymarch as rm


@pytest.mark.parametrize("make,message", [
    (lambda: rm.sphere(-1), "root.sphere.radius: must be > 0, got -1"),
    (lambda: rm.sphere(float("nan")), "root.sphere.radius: must be a finite number, got nan"),
    (lambda: rm.sphere("big"), "root.sphere.radius: invalid type: string \"big\", expected f32"),
    (lambda: rm.torus(1, 2), "root.torus.minor: must be < major (1), got 2"),
    (lambda: rm.Shape({"union": [{"sphere": {"radius": 1}}, {"torus": {"major": 1, "minor": 2}}]}),
     "root.union[1].torus.minor: must be < major (1), got 2"),
    (lambda: rm.union(rm.sphere(1), rm.box(1), k=-1), "root.smooth_union.k"),
    (lambda: rm.union(rm.sphere(1), rm.box(1), k=0.1, blend="wobbly"), "root.smooth_union.blend"),
    (lambda: rm.box([1, 2]), "root.box.half_size"),
    (lambda: rm.sphere(1).rotate([0, 0, 0], 10), "root.rotate"),
    (lambda: rm.sphere(1).scale(0), "root.scale"),
    (lambda: rm.sphere(1).repeat([0, 0, 0]), "root.repeat.spacing"),
    (lambda: rm.mesh("no/such/file.obj"), "root.mesh.path"),
    (lambda: rm.Shape({"sphere": {"radius": 1}, "box": {"half_size": [1, 1, 1]}}), "exactly one shape"),
    (lambda: rm.Shape({"sphear": {"radius": 1}}), "unknown field `sphear`"),
])
def test_bad_parameters_raise_value_error_with_the_path(make, message):
    with pytest.raises(ValueError) as e:
        make()
    assert message in str(e.value)


def test_the_message_is_the_clis(tmp_path, cli):
    import subprocess

    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"camera": {"position": [0, 1, -4], "look_at": [0, 0, 0]},
                                "root": {"union": [{"sphere": {"radius": 1}}, {"torus": {"major": 1, "minor": -2}}]}},
                               indent=1))
    with pytest.raises(ValueError) as e:
        rm.load(path)
    r = subprocess.run([cli, "render", str(path), "-o", str(tmp_path / "x.png")], capture_output=True, text=True)
    assert r.returncode == 2
    assert str(e.value) in r.stderr, (str(e.value), r.stderr)
    assert "root.union[1].torus.minor" in str(e.value) and "line " in str(e.value)


def test_bad_scene_blocks_name_their_path():
    with pytest.raises(ValueError, match=r"camera.fov_y"):
        rm.Scene(rm.sphere(1), camera={"position": [0, 0, -5], "look_at": [0, 0, 0], "fov_y": 500})
    with pytest.raises(ValueError, match=r"materials.red.roughness"):
        rm.Scene(rm.sphere(1).material("red"), materials={"red": {"roughness": 7}})
    with pytest.raises(ValueError, match="unknown material `blue`"):
        rm.Scene(rm.sphere(1).material("blue"), materials={"red": {}})


def test_bad_render_settings_and_points():
    scene = rm.Scene(rm.sphere(1))
    with pytest.raises(ValueError, match=r"render.width: must be in 1..=16384, got 0"):
        scene.render(width=0)
    with pytest.raises(ValueError, match="backend"):
        scene.render(width=4, height=4, backend="quantum")
    with pytest.raises(ValueError, match="accel"):
        scene.render(width=4, height=4, accel="octree")
    with pytest.raises(ValueError, match=r"points: expected an array of shape \(N, 3\)"):
        rm.sphere(1)(np.zeros((4, 2)))
    with pytest.raises(ValueError):
        rm.sphere(1)(np.array([["a", "b", "c"]]))
    with pytest.raises(ValueError):
        rm.load("/no/such/scene.json")
    with pytest.raises(OSError):
        scene.render(width=4, height=4, backend="cpu").save("/no/such/dir/x.png")


def test_empty_and_odd_inputs_do_not_crash():
    assert rm.sphere(1)(np.zeros((0, 3))).shape == (0,)
    assert rm.sphere(1)([0, 0, 0]).shape == (1,)
    assert rm.sphere(1)(np.zeros((3, 3), order="F")[:, :]).shape == (3,)
    big = np.full((2, 3), 1e30)
    assert np.all(np.isfinite(rm.sphere(1)(big)) | np.isinf(rm.sphere(1)(big)))
    with pytest.raises(ValueError):
        rm.union()
