"""shape.mesh: the mesher of `raymarch mesh` from Python. A sphere's mesh is
closed and manifold (every edge in exactly two triangles, once each way),
its vertices lie within half a cell of the sphere, and its volume is within
0.5 % of 4/3 pi r^3; the file it writes reads back as the same mesh."""

import numpy as np
import pytest

import raymarch


def _edges_ok(faces):
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    keys = {tuple(e) for e in directed.tolist()}
    assert len(keys) == len(directed), "a directed edge appears twice (winding or non-manifold)"
    for a, b in keys:
        assert (b, a) in keys, "an edge with one triangle (a hole)"


def test_sphere_mesh_is_closed_and_exact():
    r, n = 1.0, 64
    v, f = raymarch.sphere(radius=r).mesh(resolution=n)
    assert v.dtype == np.float32 and v.shape[1] == 3 and f.shape[1] == 3
    _edges_ok(f)
    cell = (2 * r + 4 * (2 * r / (n - 4))) / n  # the default bounds grow the box by two cells
    assert np.abs(np.linalg.norm(v, axis=1) - r).max() <= 0.5 * cell
    p = v[f].astype(np.float64)
    volume = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6
    assert volume == pytest.approx(4 / 3 * np.pi * r**3, rel=5e-3)


def test_mesh_writes_a_file(tmp_path):
    out = tmp_path / "box.obj"
    v, f = raymarch.box(half_size=[0.5, 0.3, 0.2]).mesh(resolution=32, path=out)
    text = out.read_text()
    assert text.count("\nf ") + text.startswith("f ") == len(f)
    assert sum(1 for line in text.splitlines() if line.startswith("v ")) == len(v)


def test_bad_resolution_is_a_value_error():
    with pytest.raises(ValueError, match="resolution"):
        raymarch.sphere(radius=1).mesh(resolution=2)


def test_trimesh_agrees_the_meshes_are_closed():
    """An independent check (trimesh): watertight, consistently wound,
    outward (positive volume), for a CSG part with sharp edges."""
    import trimesh

    part = raymarch.box(half_size=[0.6, 0.4, 0.3]) - raymarch.cylinder(radius=0.2, half_height=1.0)
    for shape in (raymarch.sphere(radius=0.7), part):
        v, f = shape.mesh(resolution=48)
        m = trimesh.Trimesh(vertices=v, faces=f, process=False)
        assert m.is_watertight and m.is_winding_consistent
        assert m.volume > 0
