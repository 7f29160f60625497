"""raymarch: signed distance fields as Python values.

Shapes are values: ``sphere(1) & box(0.75)``, ``a | b``, ``a - b``, and
chained methods (``.translate``, ``.rotate``, ``.scale``, ``.round``, ...).
A shape is its node in raymarch's scene format (``repr`` prints it), and
it is compiled by the same loader as the ``raymarch`` command, so a bad
parameter raises ``ValueError`` with the loader's message and path::

    >>> import raymarch as rm
    >>> rm.sphere(1).translate([0, 1, 0])
    {"sphere": {"radius": 1}, "translate": [0, 1, 0]}
    >>> rm.sphere(-1)
    Traceback (most recent call last):
    ...
    ValueError: root.sphere.radius: must be > 0, got -1

``shape(points)`` evaluates the distance at an (N, 3) array on every
core without the GIL; ``Scene(shape, ...)`` and ``load(path)`` render as
``raymarch render`` does. ``raymarch.distributed`` spreads an animation's
frames over a Dask cluster.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _raymarch
from ._raymarch import Image

__all__ = [
    "Shape", "Scene", "Image", "load", "schema", "has_gpu",
    "union", "intersect", "subtract", "xor", "intersection", "difference",
    "mesh",
    "plane", "sphere", "box", "round_box", "box_frame", "torus", "capped_torus", "link", "cylinder",
    "infinite_cylinder", "capsule", "capped_cone", "round_cone", "pyramid", "octahedron", "hex_prism",
    "tri_prism", "ellipsoid", "triangle", "quad", "cut_sphere", "vesica",
]

Vec3 = Union[float, Sequence[float], np.ndarray]
Points = np.ndarray

# Where a modifier applies inside one node: the core first, then round,
# onion, (material), scale, rotate, translate, and animate last. A chained
# method whose modifier would apply before one the node already has wraps
# the node in a one-child union, so the chain reads in order.
_ORDER = {"round": 1, "onion": 2, "scale": 4, "rotate": 5, "translate": 6, "animate": 7}


def _plain(x: Any) -> Any:
    """Python and numpy values as JSON values (shapes as their nodes)."""
    if isinstance(x, Shape):
        return x._node()
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, numbers.Integral):
        return int(x)
    if isinstance(x, numbers.Real):
        return float(x)
    if isinstance(x, str):
        return x
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if x is None:
        return None
    raise ValueError(f"cannot put a {type(x).__name__} into a scene: {x!r}")


def _not_finite(x: Any, path: str) -> Optional[str]:
    """The scene path of the first NaN or infinity in `x`."""
    if isinstance(x, float) and not math.isfinite(x):
        return f"{path}: must be a finite number, got {x}"
    if isinstance(x, dict):
        for k, v in x.items():
            m = _not_finite(v, f"{path}.{k}" if path else k)
            if m:
                return m
    if isinstance(x, list):
        for i, v in enumerate(x):
            m = _not_finite(v, f"{path}[{i}]")
            if m:
                return m
    return None


def _dumps(x: Any, path: str, indent: Optional[int] = None) -> str:
    try:
        return json.dumps(x, allow_nan=False, indent=indent)
    except ValueError:
        raise ValueError(_not_finite(x, path) or "a number is not finite") from None


def _given(**fields: Any) -> Dict[str, Any]:
    """The fields that are not None, as JSON values."""
    return {k: _plain(v) for k, v in fields.items() if v is not None}


def _vec3(v: Vec3) -> Any:
    """A number stands for the same value on the three axes."""
    if isinstance(v, numbers.Real) and not isinstance(v, bool):
        return [float(v)] * 3
    return _plain(v)


def _canon(x: Any) -> Any:
    """`x` with integers as floats, for hashing what compares equal."""
    if isinstance(x, bool):
        return x
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, dict):
        return {k: _canon(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_canon(v) for v in x]
    return x


def _points(points: Any) -> np.ndarray:
    p = np.asarray(points)
    if p.dtype not in (np.float32, np.float64):
        p = p.astype(np.float64)
    if p.ndim == 1 and p.shape[0] == 3:
        p = p.reshape(1, 3)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points: expected an array of shape (N, 3), got {p.shape}")
    return np.ascontiguousarray(p)


class Shape:
    """A signed distance field: one node of raymarch's scene format.

    Shapes are immutable values. ``repr`` is the node's JSON; two shapes
    are equal when their JSON is. Build them with the primitive functions
    (``sphere``, ``box``, ...), the operators ``|`` (union), ``&``
    (intersection) and ``-`` (difference), ``union(..., k=...)`` and its
    siblings for smooth blends, and the chained methods.

    ``Shape(node)`` takes a node as a dict (or JSON text) directly; mesh
    paths in it are relative to ``base_dir`` (default: the current
    directory, when the shape is made). A shape built from others takes
    the first one's directory.
    """

    __slots__ = ("_text", "_base", "_field")

    def __init__(self, node: Union[Mapping[str, Any], str], *, base_dir: Optional[str] = None):
        if isinstance(node, str):
            node = json.loads(node)
        text = _dumps(_plain(node), "root")
        # Absolute, so that the shape finds its meshes wherever it is
        # unpickled (a Dask worker with another working directory).
        base = os.path.abspath(base_dir if base_dir is not None else os.getcwd())
        field = _raymarch.compile_shape(text, base)
        object.__setattr__(self, "_text", text)
        object.__setattr__(self, "_base", base)
        object.__setattr__(self, "_field", field)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("shapes are immutable: methods and operators return new shapes")

    def __delattr__(self, name: str) -> None:
        raise AttributeError("shapes are immutable")

    def __reduce__(self):
        return (_restore_shape, (self._text, self._base))

    def _node(self) -> Dict[str, Any]:
        """A fresh copy of the node."""
        return json.loads(self._text)

    def _derive(self, node: Mapping[str, Any]) -> "Shape":
        """A shape built from this one (and maybe others): its mesh paths are
        relative to this one's directory."""
        return Shape(node, base_dir=self._base)

    # What it is.
    def json(self, indent: Optional[int] = None) -> str:
        """The node as scene-format JSON text."""
        return self._text if indent is None else json.dumps(self._node(), indent=indent)

    def to_dict(self) -> Dict[str, Any]:
        """The node as a dict (a copy)."""
        return self._node()

    def __repr__(self) -> str:
        return self._text

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Shape) and self._node() == other._node()

    def __hash__(self) -> int:
        return hash(json.dumps(_canon(self._node()), sort_keys=True))

    # Evaluation.
    def __call__(self, points: Points) -> np.ndarray:
        """Distances at an (N, 3) float32 or float64 array: an (N,) float32
        array. Runs on every core, with the GIL released; the array is read
        in place, so do not write to it from another thread meanwhile."""
        return self._field.distance(_points(points))

    def distance(self, points: Points) -> np.ndarray:
        """The same as calling the shape: ``shape.distance(p) == shape(p)``."""
        return self(points)

    def gradient(self, points: Points) -> np.ndarray:
        """Gradients at an (N, 3) array, (N, 3) float32, by central
        differences with step h = 1e-3 (1 + max |p_i|)."""
        return self._field.gradient(_points(points)).reshape(-1, 3)

    def bounds(self) -> Tuple[Tuple[float, float, float], Tuple[float, float, float]]:
        """Bounding box ((min x, y, z), (max x, y, z)); infinite along an
        axis where the shape is (a plane, an infinite repetition)."""
        lo, hi = self._field.bounds()
        return tuple(lo), tuple(hi)  # type: ignore[return-value]

    @property
    def exact(self) -> bool:
        """True when the value is the Euclidean distance, False when it is a
        bound (never more than the distance), as ``raymarch info`` says."""
        return self._field.exact

    @property
    def lipschitz(self) -> float:
        """Lipschitz bound of the field, as ``raymarch info`` says."""
        return self._field.lipschitz

    def mesh(self, resolution: int = 256, bounds=None, path=None) -> Tuple[np.ndarray, np.ndarray]:
        """A watertight, manifold triangle mesh of the surface, as ``raymarch
        mesh`` makes it (dual contouring; ``resolution`` cells along the
        longest side of ``bounds``, by default the shape's finite box grown by
        two cells): ``(vertices (V, 3) float32, faces (T, 3) uint32)``,
        counter-clockwise seen from outside. With ``path`` (.glb .gltf .obj
        .stl .ply) it is also written there, atomically."""
        if bounds is not None:
            lo, hi = bounds
            bounds = (tuple(float(x) for x in lo), tuple(float(x) for x in hi))
        v, f = self._field.mesh(int(resolution), bounds, None if path is None else os.fspath(path))
        return v.reshape(-1, 3), f.reshape(-1, 3)

    # Booleans.
    def __or__(self, other: "Shape") -> "Shape":
        return union(self, other)

    def __and__(self, other: "Shape") -> "Shape":
        return intersect(self, other)

    def __sub__(self, other: "Shape") -> "Shape":
        return subtract(self, other)

    def __xor__(self, other: "Shape") -> "Shape":
        return xor(self, other)

    def union(self, *others: "Shape", k: Optional[float] = None, blend: Optional[str] = None) -> "Shape":
        """``union(self, *others, k=k, blend=blend)``."""
        return union(self, *others, k=k, blend=blend)

    def intersect(self, *others: "Shape", k: Optional[float] = None, blend: Optional[str] = None) -> "Shape":
        """``intersect(self, *others, k=k, blend=blend)``."""
        return intersect(self, *others, k=k, blend=blend)

    def subtract(self, *others: "Shape", k: Optional[float] = None, blend: Optional[str] = None) -> "Shape":
        """``subtract(self, *others, k=k, blend=blend)``."""
        return subtract(self, *others, k=k, blend=blend)

    intersection = intersect
    difference = subtract

    # Modifiers and transforms.
    def _modify(self, key: str, value: Any) -> "Shape":
        node = self._node()
        if key != "material":
            level = _ORDER[key]
            if any(_ORDER.get(k, 0) >= level for k in node):
                node = {"union": [node]}
        node[key] = value
        return self._derive(node)

    def translate(self, offset: Vec3) -> "Shape":
        """Moves the shape by ``offset`` [x, y, z]."""
        return self._modify("translate", _vec3(offset))

    def rotate(self, axis: Optional[Vec3] = None, degrees: Optional[float] = None, *,
               euler: Optional[Vec3] = None, quaternion: Optional[Sequence[float]] = None) -> "Shape":
        """Rotates the shape: ``degrees`` counter-clockwise about ``axis``,
        or ``euler=[x, y, z]`` degrees (about X, then Y, then Z), or
        ``quaternion=[x, y, z, w]``."""
        euler = _vec3(euler) if euler is not None else None
        return self._modify("rotate", _given(axis=axis, degrees=degrees, euler=euler, quaternion=quaternion))

    def scale(self, factor: Vec3) -> "Shape":
        """Scales the shape: a number (exact) or [x, y, z] (a bound)."""
        return self._modify("scale", _plain(factor))

    def round(self, radius: float) -> "Shape":
        """Inflates the shape by ``radius`` (rounds its edges)."""
        return self._modify("round", _plain(radius))

    def onion(self, thickness: float) -> "Shape":
        """Keeps a shell of half thickness ``thickness`` around the surface."""
        return self._modify("onion", _plain(thickness))

    def material(self, name: str) -> "Shape":
        """Names the material of the shape (children without one inherit it);
        the scene's ``materials`` defines it."""
        return self._modify("material", _plain(name))

    def animate(self, *, keyframes: Optional[Sequence[Mapping[str, Any]]] = None, loop: bool = False,
                spin: Optional[Mapping[str, Any]] = None, bob: Optional[Mapping[str, Any]] = None) -> "Shape":
        """Moves the shape over time, as the scene format's ``animate``:
        ``keyframes=[{"time": 0, "translate": [...]}, ...]``, ``loop``,
        ``spin={"axis": [...], "period": s}``, ``bob={"axis", "amplitude", "period"}``."""
        a = _given(keyframes=list(keyframes) if keyframes is not None else None, spin=spin, bob=bob)
        if loop:
            a["loop"] = True
        return self._modify("animate", a)

    # Domain operators.
    def _domain(self, key: str, **params: Any) -> "Shape":
        params["child"] = self._node()
        return self._derive({key: params})

    def repeat(self, spacing: Vec3, count: Optional[Union[int, Sequence[int]]] = None) -> "Shape":
        """Repeats the shape on a grid of cell size ``spacing`` (0 leaves an
        axis alone), ``count`` copies per axis centred on the origin, or
        forever. The shape must fit inside one cell."""
        params: Dict[str, Any] = {"spacing": _vec3(spacing)}
        if count is not None:
            params["count"] = [int(count)] * 3 if isinstance(count, numbers.Integral) else _plain(count)
        return self._domain("repeat", **params)

    def twist(self, rate: float) -> "Shape":
        """Twists the shape around Y by ``rate`` radians per unit of height."""
        return self._domain("twist", rate=_plain(rate))

    def bend(self, rate: float) -> "Shape":
        """Bends the shape in the XY plane by ``rate`` radians per unit along X."""
        return self._domain("bend", rate=_plain(rate))

    def mirror(self, axes: Union[str, Sequence[bool]] = "x") -> "Shape":
        """Mirrors the shape across coordinate planes: ``"x"``, ``"xz"``, or
        [bool, bool, bool]; the half on the positive side is kept."""
        return self._domain("mirror", axes=_plain(axes))

    def elongate(self, size: Vec3) -> "Shape":
        """Stretches the shape by ``size`` on each side of the origin, per axis."""
        return self._domain("elongate", size=_vec3(size))

    # fogleman/sdf's names for the same operations.
    def shell(self, thickness: float) -> "Shape":
        """fogleman/sdf's ``shell``: a shell of full ``thickness`` (``onion(thickness / 2)``)."""
        return self.onion(_plain(thickness) / 2)

    def dilate(self, radius: float) -> "Shape":
        """fogleman/sdf's ``dilate``: ``round(radius)``."""
        return self.round(radius)


def _restore_shape(text: str, base: Optional[str]) -> Shape:
    return Shape(text, base_dir=base)


def _boolean(key: str, shapes: Sequence[Shape], k: Optional[float], blend: Optional[str], flatten_all: bool) -> Shape:
    if not shapes:
        raise ValueError(f"{key}: needs at least one shape")
    for s in shapes:
        if not isinstance(s, Shape):
            raise ValueError(f"{key}: expected shapes, got a {type(s).__name__}")
    children: List[Dict[str, Any]] = []
    for i, s in enumerate(shapes):
        n = s._node()
        if k is None and list(n) == [key] and (flatten_all or i == 0):
            children.extend(n[key])
        else:
            children.append(n)
    if k is None:
        node: Dict[str, Any] = {key: children}
    else:
        smooth: Dict[str, Any] = {"k": _plain(k)}
        if blend is not None:
            smooth["blend"] = blend
        smooth["children"] = children
        node = {f"smooth_{key}": smooth}
    return shapes[0]._derive(node)


def union(*shapes: Shape, k: Optional[float] = None, blend: Optional[str] = None) -> Shape:
    """Inside any of the shapes. With ``k``, the smooth union of blend
    radius ``k`` (``blend="quadratic"``, the default, or ``"cubic"``)."""
    return _boolean("union", shapes, k, blend, True)


def intersect(*shapes: Shape, k: Optional[float] = None, blend: Optional[str] = None) -> Shape:
    """Inside all of the shapes; with ``k``, smoothly."""
    return _boolean("intersect", shapes, k, blend, True)


def subtract(*shapes: Shape, k: Optional[float] = None, blend: Optional[str] = None) -> Shape:
    """The first shape minus all the others; with ``k``, smoothly."""
    return _boolean("subtract", shapes, k, blend, False)


def xor(*shapes: Shape) -> Shape:
    """Inside exactly one of two shapes (folded left for more)."""
    return _boolean("xor", shapes, None, None, False)


intersection = intersect
difference = subtract


def mesh(path: Union[str, os.PathLike], shading: Optional[str] = None) -> Shape:
    """A triangle mesh from an OBJ, glTF or GLB file (signed when closed).
    A relative path is relative to the current directory. ``shading`` is
    ``"smooth"`` (the file's corner normals, or area-weighted ones with a 30°
    crease angle, interpolated) or ``"flat"`` (each triangle's plane); by
    default smooth when the file carries vertex normals, flat otherwise."""
    node: Dict[str, Any] = {"path": os.fspath(path)}
    if shading is not None:
        node["shading"] = shading
    return Shape({"mesh": node})


def _prim(key: str, **params: Any) -> Shape:
    return Shape({key: params})


def plane(normal: Vec3 = (0, 1, 0), offset: float = 0.0) -> Shape:
    """Half-space below a plane: ``dot(p, normal) <= offset`` is inside."""
    return _prim("plane", normal=_plain(normal), offset=_plain(offset))


def sphere(radius: float = 1.0) -> Shape:
    """Sphere of ``radius`` centred on the origin."""
    return _prim("sphere", radius=_plain(radius))


def box(half_size: Vec3 = 1.0) -> Shape:
    """Axis-aligned box of half extents ``half_size`` (a number for a cube).
    fogleman/sdf's ``box(size)`` is ``box(size / 2)``."""
    return _prim("box", half_size=_vec3(half_size))


def round_box(half_size: Vec3, radius: float) -> Shape:
    """Box with edges rounded by ``radius``; ``half_size`` includes the rounding."""
    return _prim("round_box", half_size=_vec3(half_size), radius=_plain(radius))


def box_frame(half_size: Vec3, thickness: float) -> Shape:
    """The twelve edges of a box, bars of half thickness ``thickness``."""
    return _prim("box_frame", half_size=_vec3(half_size), thickness=_plain(thickness))


def torus(major: float, minor: float) -> Shape:
    """Torus in the XZ plane: ring radius ``major``, tube radius ``minor``."""
    return _prim("torus", major=_plain(major), minor=_plain(minor))


def capped_torus(major: float, minor: float, angle: float) -> Shape:
    """Arc of a torus in the XY plane, symmetric about +Y, of half aperture
    ``angle`` degrees."""
    return _prim("capped_torus", major=_plain(major), minor=_plain(minor), angle=_plain(angle))


def link(half_length: float, major: float, minor: float) -> Shape:
    """Chain link: a torus in the XY plane stretched by ``half_length`` along Y."""
    return _prim("link", half_length=_plain(half_length), major=_plain(major), minor=_plain(minor))


def cylinder(radius: float, half_height: float) -> Shape:
    """Cylinder around Y, capped at +-``half_height``."""
    return _prim("cylinder", radius=_plain(radius), half_height=_plain(half_height))


def infinite_cylinder(radius: float) -> Shape:
    """Infinite cylinder around the Y axis (fogleman/sdf's ``cylinder``,
    which runs along Z)."""
    return _prim("infinite_cylinder", radius=_plain(radius))


def capsule(a: Vec3, b: Vec3, radius: float) -> Shape:
    """The segment from ``a`` to ``b``, inflated by ``radius``."""
    return _prim("capsule", a=_vec3(a), b=_vec3(b), radius=_plain(radius))


def capped_cone(half_height: float, bottom_radius: float, top_radius: float) -> Shape:
    """Cone frustum around Y between y = -``half_height`` and +``half_height``."""
    return _prim("capped_cone", half_height=_plain(half_height), bottom_radius=_plain(bottom_radius),
                 top_radius=_plain(top_radius))


def round_cone(bottom_radius: float, top_radius: float, height: float) -> Shape:
    """Two spheres on the Y axis, ``height`` apart, and their hull."""
    return _prim("round_cone", bottom_radius=_plain(bottom_radius), top_radius=_plain(top_radius),
                 height=_plain(height))


def pyramid(height: float, base: float = 1.0) -> Shape:
    """Square pyramid of side ``base`` on the XZ plane, apex at y = ``height``."""
    return _prim("pyramid", base=_plain(base), height=_plain(height))


def octahedron(size: float) -> Shape:
    """Regular octahedron with vertices at distance ``size`` on the axes."""
    return _prim("octahedron", size=_plain(size))


def hex_prism(radius: float, half_length: float) -> Shape:
    """Hexagonal prism along Z."""
    return _prim("hex_prism", radius=_plain(radius), half_length=_plain(half_length))


def tri_prism(half_side: float, half_length: float) -> Shape:
    """Triangular prism along Z."""
    return _prim("tri_prism", half_side=_plain(half_side), half_length=_plain(half_length))


def ellipsoid(radii: Vec3) -> Shape:
    """Ellipsoid of semi-axes ``radii`` (a bound, not exact)."""
    return _prim("ellipsoid", radii=_vec3(radii))


def triangle(a: Vec3, b: Vec3, c: Vec3) -> Shape:
    """One triangle (unsigned distance)."""
    return _prim("triangle", a=_vec3(a), b=_vec3(b), c=_vec3(c))


def quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> Shape:
    """Planar convex quad (unsigned distance)."""
    return _prim("quad", a=_vec3(a), b=_vec3(b), c=_vec3(c), d=_vec3(d))


def cut_sphere(radius: float, cut: float) -> Shape:
    """Sphere with its top cut off at y = ``cut``."""
    return _prim("cut_sphere", radius=_plain(radius), cut=_plain(cut))


def vesica(a: Vec3, b: Vec3, width: float) -> Shape:
    """Lens between points ``a`` and ``b``: two sphere caps swept round the
    segment, ``width`` its half width at the middle."""
    return _prim("vesica", a=_vec3(a), b=_vec3(b), width=_plain(width))


# Scenes.

_DEFAULT_LIGHTS = [{"type": "directional", "direction": [-0.4, -1.0, 0.5], "intensity": 2.5, "softness": 16}]


def _framing(shape: Shape) -> Dict[str, Any]:
    """A camera that frames the shape's box from the front, above and right."""
    lo, hi = (np.array(v, dtype=np.float64) for v in shape.bounds())
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return {"position": [0.0, 1.5, -5.0], "look_at": [0.0, 0.5, 0.0], "fov_y": 40.0}
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    distance = 1.1 * radius / math.sin(math.radians(20))
    d = np.array([0.45, 0.5, -1.0])
    eye = centre + d / np.linalg.norm(d) * distance
    return {"position": eye.tolist(), "look_at": centre.tolist(), "fov_y": 40.0}


class Scene:
    """A scene: a root shape, a camera, lights, materials, an environment
    and render settings, exactly as a scene file holds them.

    ``Scene(shape)`` frames the shape with a camera and one directional
    light when ``camera`` and ``lights`` are not given (``lights=[]`` for
    none). The other arguments are the scene file's blocks, as dicts:
    ``materials={"red": {"color": [0.8, 0.1, 0.1]}}``, ``render={"width":
    640, "samples": 4}``; errors name their path (``camera.fov_y: ...``).
    """

    __slots__ = ("_data", "_allow")

    def __init__(self, root: Shape, camera: Optional[Mapping[str, Any]] = None,
                 lights: Optional[Sequence[Mapping[str, Any]]] = None,
                 materials: Optional[Mapping[str, Mapping[str, Any]]] = None,
                 environment: Optional[Mapping[str, Any]] = None,
                 render: Optional[Mapping[str, Any]] = None):
        if not isinstance(root, Shape):
            raise ValueError(f"root: expected a Shape, got a {type(root).__name__}")
        file: Dict[str, Any] = {"camera": _plain(camera) if camera is not None else _framing(root),
                                "lights": _plain(lights) if lights is not None else _DEFAULT_LIGHTS}
        file.update(_given(materials=materials, environment=environment, render=render))
        file["root"] = root._node()
        text = _dumps(file, "", indent=2)
        object.__setattr__(self, "_data", _raymarch.parse_scene(text, root._base, True))
        object.__setattr__(self, "_allow", True)

    @classmethod
    def _wrap(cls, data: Any, allow: bool) -> "Scene":
        s = cls.__new__(cls)
        object.__setattr__(s, "_data", data)
        object.__setattr__(s, "_allow", allow)
        return s

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("scenes are immutable")

    def __reduce__(self):
        return (_restore_scene, (self.json(), os.path.abspath(self._data.base_dir), self._allow))

    def json(self) -> str:
        """The scene file's text."""
        return self._data.text

    def to_dict(self) -> Dict[str, Any]:
        """The scene file as a dict (a copy)."""
        return json.loads(self._data.text)

    def __repr__(self) -> str:
        return f"raymarch.Scene({self._data.text})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Scene) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]

    @property
    def root(self) -> Shape:
        """The root shape (mesh paths relative to the scene's directory)."""
        return Shape(self.to_dict()["root"], base_dir=os.path.abspath(self._data.base_dir))

    @property
    def camera(self) -> Dict[str, Any]:
        """The camera block."""
        return self.to_dict()["camera"]

    @property
    def lights(self) -> List[Dict[str, Any]]:
        """The lights."""
        return self.to_dict().get("lights", [])

    @property
    def materials(self) -> Dict[str, Dict[str, Any]]:
        """The named materials."""
        return self.to_dict().get("materials", {})

    @property
    def environment(self) -> Dict[str, Any]:
        """The environment block (empty: the defaults)."""
        return self.to_dict().get("environment", {})

    @property
    def settings(self) -> Dict[str, Any]:
        """The file's ``render`` block (empty: the defaults)."""
        return self.to_dict().get("render", {})

    @property
    def base_dir(self) -> str:
        """The directory the scene's mesh paths are relative to."""
        return os.fspath(self._data.base_dir)

    def warnings(self) -> List[str]:
        """Load-time warnings: open or non-manifold meshes."""
        return self._data.warnings()

    def save(self, path: Union[str, os.PathLike]) -> None:
        """Writes the scene file (atomically), readable by ``raymarch`` and ``load``."""
        path = os.fspath(path)
        tmp = os.path.join(os.path.dirname(path) or ".", f".{os.path.basename(path)}.{os.getpid()}.tmp")
        try:
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(self.json())
                if not self.json().endswith("\n"):
                    f.write("\n")
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)

    def render(self, width: Optional[int] = None, height: Optional[int] = None, samples: Optional[int] = None,
               backend: str = "auto", time: Optional[float] = None, *, frame: Optional[int] = None,
               fps: float = 24.0, accel: Optional[str] = None, shadows: Optional[bool] = None,
               ao: Optional[bool] = None, threads: int = 0) -> Image:
        """Renders the scene as ``raymarch render`` does, with the GIL released.

        Unset arguments keep the file's ``render`` settings. ``backend`` is
        ``"cpu"``, ``"gpu"`` or ``"auto"`` (a hardware GPU when there is one,
        as the CLI decides; ``image.notices`` says what it chose). ``time``
        poses animated nodes (seconds); ``frame=i`` poses them at ``i / fps``,
        as ``--frames`` does. ``accel`` is ``"cells"`` (the default),
        ``"naive"``, ``"bvh"`` or ``"kdtree"``; ``shadows`` and ``ao`` switch those off or on;
        ``threads`` bounds the cell build as well as the frame; ``threads=0``
        uses every core. Returns an :class:`Image`.
        """
        settings = self._data.settings(width, height, samples, time, frame, fps, accel, shadows, ao)
        return self._data.render(settings, backend, threads)


def _restore_scene(text: str, base: str, allow: bool) -> Scene:
    return Scene._wrap(_raymarch.parse_scene(text, base, allow), allow)


def load(path: Union[str, os.PathLike], *, allow_outside_paths: bool = False) -> Scene:
    """Loads a scene file, with the CLI's checks and messages. Mesh paths
    must stay inside the file's directory unless ``allow_outside_paths``."""
    return Scene._wrap(_raymarch.load_scene(os.fspath(path), allow_outside_paths), allow_outside_paths)


def schema() -> Dict[str, Any]:
    """The scene format's JSON Schema."""
    return json.loads(_raymarch.schema())


def has_gpu() -> bool:
    """True when this build has the GPU backend (the ``gpu`` cargo feature)."""
    return _raymarch.has_gpu()
