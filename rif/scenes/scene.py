"""Scenes described in TOML, and their exact G-buffer (docs/design.md §1 frame).

A scene is a camera, a light grid, ``I_max``, the channel count, materials and objects
(plane, sphere, height field, Gaussian blob, OBJ mesh). :func:`gbuffer` casts one ray
per pixel centre against every object (nearest hit wins) in vectorised NumPy.

TOML format (every key is checked; an unknown key is an error)::

    name = "lambert-sphere"        # optional, default: the file's stem
    description = "..."            # optional
    i_max = 0.05                   # exposure of greylevel 255 (> 0)
    i_max_rule = "..."             # optional: how i_max was chosen (documentation only)
    channels = 1                   # 1 (Y) or 3 (R, G, B)
    shadows = false                # optional: cast shadow rays (default false: local only)

    [camera]
    width = 160                    # pixels
    height = 120
    fov_deg = 40.0                 # horizontal field of view (square pixels), or:
    # fx = 200.0, fy = 200.0, cx = 79.5, cy = 59.5   (OpenCV intrinsics, pixels)
    position = [0.0, 0.0, -1.0]    # centre C; its z must be <= 0 (behind or on the qr plane)
    # look_at = [0, 0, 3]          # optional: aim the optical axis at this point, with
    # down = [0, 1, 0]             #   image rows along this world direction (default +y)
    # R = [[1,0,0],[0,1,0],[0,0,1]]  # optional camera-to-world rotation (default identity)

    [grid]                         # the light grid on the qr plane z = 0
    q = [-1.5, 1.5]                # q (world x) range, both ends are samples
    r = [-1.5, 1.5]                # r (world y) range
    spacing = 0.1                  # largest allowed spacing (the grid spans the ranges exactly)

    [[materials]]
    name = "white"
    color = [1.0, 1.0, 1.0]        # per-channel factor on the BRDF; one channel uses its mean
    brdf = { model = "lambert", rho = 0.3 }   # any rif.theory.brdf.brdf_from_dict table, or a
                                              # parse_brdf string such as "glossy"

    [[objects]]
    kind = "sphere"                # plane | sphere | heightfield | blob | mesh
    material = "white"
    center = [0.0, 0.0, 3.0]
    radius = 1.0
    # tangent = [1, 0, 0]          # any object: world direction projected into the surface
    #                              # to give the BRDF tangent t (anisotropic materials)

Object keys: ``plane``: ``center``, ``normal`` (default ``[0, 0, -1]``, facing the
camera), optional ``size = [w, h]`` (axes: ``tangent`` projected, then ``normal x
tangent``) or ``radius``. ``sphere``: ``center``, ``radius``. ``heightfield``: ``z_base``,
``center = [x, y]`` (default 0), ``size = [w, h]`` or ``radius`` (disc footprint),
``scale`` (default 1), and ``relief = [{type = "gauss"|"ring"|"waves", ...}, ...]`` (see
:class:`rif.scenes.implicit.ProceduralRelief`) or ``file = "map.npy"`` (a 2-D array over the
footprint's bounding rectangle, rows along y); ``material2`` with ``level2`` paints the
second material where ``relief >= level2``. ``blob``: ``balls = [[cx, cy, cz, sigma,
weight], ...]``, ``threshold`` (default 0.5), optional ``z_min`` (move the blob along z
so its nearest point is exactly there). ``mesh``: ``file = "x.obj"``, ``scale`` (number
or 3-vector, default 1), ``translate`` (default 0). Files are relative to the TOML file.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from rif.theory.brdf import BRDF, brdf_from_dict, parse_brdf
from rif.errors import InputError
from rif.limits import check_count
from rif.core.field import Camera, LightGrid
from rif.scenes.implicit import ArrayRelief, Blob, HeightField, ProceduralRelief
from rif.resources import resource_dir
from rif.scenes.shapes import Mesh, Plane, Sphere, project_tangent, read_obj

Shape = Plane | Sphere | HeightField | Blob | Mesh
KINDS = ("plane", "sphere", "heightfield", "blob", "mesh")


class SceneError(InputError):
    """A scene file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True, eq=False)
class Material:
    """A BRDF and a colour: float64 ``color`` ``(3,)`` multiplies the BRDF per channel
    (a one-channel scene uses ``color.mean()``)."""

    name: str
    brdf: BRDF
    color: np.ndarray

    def factor(self, channels: int) -> np.ndarray:
        """The colour factor for ``channels`` (1: the mean), float64 ``(channels,)``."""
        return self.color.copy() if channels == 3 else np.array([self.color.mean()])


@dataclass(frozen=True, eq=False)
class Scene:
    """A described scene. ``objects`` hold material indices into ``materials``."""

    name: str
    camera: Camera
    grid: LightGrid
    i_max: float
    channels: int
    objects: tuple[Shape, ...]
    materials: tuple[Material, ...]
    shadows: bool = False
    description: str = ""
    source: str = ""

    def with_resolution(self, width: int, height: int) -> Scene:
        """The same scene seen at another resolution (same field of view)."""
        if int(width) < 1 or int(height) < 1:
            raise SceneError(f"resolution must be positive, not {width}x{height}")
        check_resolution(int(width), int(height), f"resolution {width}x{height}")
        return replace(self, camera=self.camera.with_resolution(int(width), int(height)))

    def with_grid(self, grid: LightGrid) -> Scene:
        return replace(self, grid=grid)


@dataclass(frozen=True, eq=False)
class GBuffer:
    """Per-pixel surface data of a scene's camera, all float64 unless stated.

    ``position`` ``(H, W, 3)`` world hit point (0 where nothing); ``depth`` ``(H, W)``
    distance from ``C`` along the unit viewing ray (``inf`` where nothing); ``normal``
    and ``tangent`` ``(H, W, 3)`` unit, orthogonal (0 where nothing); ``view`` ``(H, W,
    3)`` unit vector from the surface towards the camera; ``material`` int16 ``(H, W)``
    (-1 where nothing); ``coverage`` bool ``(H, W)``.
    """

    position: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    tangent: np.ndarray
    view: np.ndarray
    material: np.ndarray
    coverage: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth.shape


# float64 values per pixel alive while the G-buffer and one light's exposure are computed
# (rays, hits, normals, tangents, views, positions and the shapes' temporaries): an estimate
# that errs high, what the size budget checks a resolution against.
PIXEL_WORK_BYTES = 40 * 8


def check_resolution(width: int, height: int, what: str) -> None:
    """Refuse a ``width`` x ``height`` image whose rendering would not fit in memory."""
    check_count(float(width) * float(height), PIXEL_WORK_BYTES, what)


def cast(objects, origins, dirs, t_min: float = 0.0, t_max: float = np.inf):
    """Nearest hit over ``objects``: ``(t (N,), normal (N,3), material int16 (N,),
    object int (N,))`` with ``inf`` / 0 / -1 / -1 where nothing is hit."""
    d = np.asarray(dirs, dtype=np.float64).reshape(-1, 3)
    t = np.full(len(d), np.inf)
    nrm = np.zeros((len(d), 3))
    mat = np.full(len(d), -1, np.int16)
    who = np.full(len(d), -1, np.int64)
    for k, obj in enumerate(objects):
        tk, nk, mk = obj.intersect(origins, d, t_min, t_max)
        better = tk < t
        t[better], nrm[better], mat[better], who[better] = tk[better], nk[better], mk[better], k
    return t, nrm, mat, who


def gbuffer(scene: Scene) -> GBuffer:
    """Ray cast the scene from its camera: one ray per pixel centre, exact hits."""
    cam = scene.camera
    h, w = cam.height, cam.width
    d = cam.rays().reshape(-1, 3)
    t, nrm, mat, who = cast(scene.objects, cam.C, d)
    hit = np.isfinite(t)
    pos = np.zeros_like(d)
    pos[hit] = cam.C + t[hit, None] * d[hit]
    tan = np.zeros_like(d)
    for k, obj in enumerate(scene.objects):
        sel = who == k
        if sel.any():
            tan[sel] = project_tangent(nrm[sel], obj.tangent)
    view = np.where(hit[:, None], -d, 0.0)
    return GBuffer(pos.reshape(h, w, 3), t.reshape(h, w), nrm.reshape(h, w, 3),
                   tan.reshape(h, w, 3), view.reshape(h, w, 3), mat.reshape(h, w),
                   hit.reshape(h, w))


# --------------------------------------------------------------------------- loading
def list_presets() -> list[str]:
    """Names of the shipped scenes (``assets/scenes/<name>.toml``), sorted."""
    return sorted(p.stem for p in (resource_dir("assets") / "scenes").glob("*.toml"))


def scene_path(name_or_path: str | Path) -> Path:
    """The TOML file of a preset name or a path."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    if p.suffix == ".toml" or len(p.parts) > 1:
        raise SceneError(f"scene file {p} does not exist")
    preset = resource_dir("assets") / "scenes" / f"{name_or_path}.toml"
    if not preset.is_file():
        raise SceneError(f"unknown scene {str(name_or_path)!r}: give a TOML path or one of "
                         f"{', '.join(list_presets())}")
    return preset


def load_scene(name_or_path: str | Path) -> Scene:
    """Load a preset by name (``rif.scenes.scene.list_presets()``) or a scene TOML file."""
    path = scene_path(name_or_path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"cannot read scene {path}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: not valid TOML: {exc}") from None
    return _build(_Table(data, "", path), path)


# Magnitudes a scene's numbers may have: coordinates and vectors (scene units), and
# scalars (I_max, radii, scales); beyond them squared distances overflow float64.
MAX_VALUE = 1e6
MAX_NUMBER = 1e12


class _Table:
    """A TOML table with checked accessors; errors name ``file: location.key``."""

    _MISSING = object()

    def __init__(self, data, where: str, path: Path):
        self.where, self.path = where, path
        if not isinstance(data, dict):
            raise self.error("", f"must be a table, not {data!r}")
        self.data = data

    def error(self, key: str, what: str) -> SceneError:
        loc = ".".join(x for x in (self.where, key) if x) or "top level"
        return SceneError(f"{self.path}: {loc} {what}")

    def raw(self, key: str, default=_MISSING):
        if key in self.data:
            return self.data[key]
        if default is _Table._MISSING:
            raise self.error(key, "is missing")
        return default

    def number(self, key: str, default=_MISSING, lo=None, positive=False, hi=None) -> float:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int | float) or not abs(v) <= MAX_NUMBER:
            raise self.error(key, f"must be a number in [-{MAX_NUMBER:g}, {MAX_NUMBER:g}], not {v!r}")
        if positive and not v > 0:
            raise self.error(key, f"must be > 0, not {v!r}")
        if lo is not None and v < lo:
            raise self.error(key, f"must be >= {lo}, not {v!r}")
        if hi is not None and v > hi:
            raise self.error(key, f"must be <= {hi}, not {v!r}")
        return float(v)

    def integer(self, key: str, default=_MISSING, choices=None, lo=None) -> int:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(key, f"must be an integer, not {v!r}")
        if choices is not None and v not in choices:
            raise self.error(key, f"must be one of {list(choices)}, not {v!r}")
        if lo is not None and v < lo:
            raise self.error(key, f"must be >= {lo}, not {v!r}")
        return v

    def vector(self, key: str, n: int, default=_MISSING) -> np.ndarray:
        v = self.raw(key, default)
        ok = isinstance(v, list | tuple) and len(v) == n and all(
            isinstance(x, int | float) and not isinstance(x, bool) and abs(x) <= MAX_VALUE for x in v)
        if not ok:
            raise self.error(key, f"must be a list of {n} numbers in [-{MAX_VALUE:g}, {MAX_VALUE:g}], "
                                  f"not {str(v)[:80]}")
        return np.array(v, dtype=np.float64)

    def string(self, key: str, default=_MISSING) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str):
            raise self.error(key, f"must be a string, not {v!r}")
        return v

    def boolean(self, key: str, default=_MISSING) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            raise self.error(key, f"must be true or false, not {v!r}")
        return v

    def table(self, key: str) -> _Table:
        return _Table(self.raw(key), ".".join(x for x in (self.where, key) if x), self.path)

    def tables(self, key: str) -> list[_Table]:
        v = self.raw(key)
        if not isinstance(v, list) or not v:
            raise self.error(key, f"must be a non-empty array of tables ([[{key}]]), not {v!r}")
        return [_Table(x, f"{key}[{i}]", self.path) for i, x in enumerate(v)]

    def done(self, known: tuple[str, ...]) -> None:
        extra = sorted(set(self.data) - set(known))
        if extra:
            raise self.error(extra[0], f"is not a known key (known here: {', '.join(known)})")


def _build(top: _Table, path: Path) -> Scene:
    name = top.string("name", path.stem)
    description = top.string("description", "")
    top.string("i_max_rule", "")
    i_max = top.number("i_max", positive=True)
    channels = top.integer("channels", choices=(1, 3))
    shadows = top.boolean("shadows", False)
    camera = _camera(top.table("camera"))
    grid = _grid(top.table("grid"))
    materials = [_material(t) for t in top.tables("materials")]
    names = [m.name for m in materials]
    for i, n in enumerate(names):
        if n in names[:i]:
            raise SceneError(f"{path}: materials[{i}].name {n!r} is used twice")
    objects = tuple(_object(t, names, path.parent) for t in top.tables("objects"))
    top.done(_KEYS["top"])
    for i, obj in enumerate(objects):
        zlo = obj.z_range()[0]
        if not zlo > 0:
            raise SceneError(f"{path}: objects[{i}] reaches z = {zlo:.6g}; the scene must lie "
                             f"at z > 0 (behind the qr plane from the camera)")
    return Scene(name, camera, grid, i_max, channels, objects, tuple(materials), shadows,
                 description, str(path))


def _camera(t: _Table) -> Camera:
    width = t.integer("width", lo=1)
    height = t.integer("height", lo=1)
    try:
        check_resolution(width, height, f"x height {width}x{height}")
    except InputError as exc:
        raise t.error("width", str(exc)) from None
    pos = t.vector("position", 3)
    if pos[2] > 0:
        raise t.error("position", f"z must be <= 0 (the camera is on the qr plane's near side), "
                                  f"not {pos[2]!r}")
    if "fov_deg" in t.data:
        fov = t.number("fov_deg", positive=True, hi=179.0)
        f = 0.5 * width / math.tan(math.radians(fov) / 2)
        K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])
    else:
        fx = t.number("fx", positive=True)
        fy = t.number("fy", fx, positive=True)
        K = np.array([[fx, 0, t.number("cx", (width - 1) / 2)],
                      [0, fy, t.number("cy", (height - 1) / 2)], [0, 0, 1.0]])
    if "look_at" in t.data and "R" in t.data:
        raise t.error("look_at", "and R cannot both be given")
    if "look_at" in t.data:
        R = _look_at(t, pos, t.vector("look_at", 3), t.vector("down", 3, [0.0, 1.0, 0.0]))
    elif "R" in t.data:
        rows = t.raw("R")
        if not (isinstance(rows, list) and len(rows) == 3):
            raise t.error("R", f"must be 3 rows of 3 numbers, not {rows!r}")
        R = np.stack([_Table({"row": r}, t.where + ".R", t.path).vector("row", 3) for r in rows])
    else:
        R = np.eye(3)
    t.done(_KEYS["camera"])
    try:
        return Camera(K, R, pos, width, height)
    except InputError as exc:
        raise SceneError(f"{t.path}: camera: {exc}") from None


def _look_at(t: _Table, pos: np.ndarray, target: np.ndarray, down: np.ndarray) -> np.ndarray:
    """Camera-to-world R: optical axis towards ``target``, image rows along ``down``."""
    z = target - pos
    if not np.linalg.norm(z) > 0:
        raise t.error("look_at", "must differ from the camera position")
    z = z / np.linalg.norm(z)
    y = down - (down @ z) * z
    if np.linalg.norm(y) < 1e-9:
        raise t.error("down", f"must not be parallel to the optical axis, not {down.tolist()}")
    y /= np.linalg.norm(y)
    return np.stack([np.cross(y, z), y, z], axis=1)


def _grid(t: _Table) -> LightGrid:
    q, r = t.vector("q", 2), t.vector("r", 2)
    spacing = t.number("spacing", positive=True)
    for key, v in (("q", q), ("r", r)):
        if not v[1] > v[0]:
            raise t.error(key, f"must be [min, max] with min < max, not {v.tolist()}")
    t.done(_KEYS["grid"])
    return LightGrid.covering((float(q[0]), float(q[1])), (float(r[0]), float(r[1])), spacing)


def _material(t: _Table) -> Material:
    name = t.string("name")
    c = t.raw("color", [1.0, 1.0, 1.0])
    color = t.vector("color", 3) if isinstance(c, list) else np.full(3, t.number("color"))
    if np.any(color < 0):
        raise t.error("color", f"must be >= 0, not {color.tolist()}")
    spec = t.raw("brdf")
    t.done(_KEYS["material"])
    try:
        brdf = parse_brdf(spec) if isinstance(spec, str) else brdf_from_dict(spec)
    except InputError as exc:
        raise SceneError(f"{t.path}: {t.where}.brdf: {exc}") from None
    return Material(name, brdf, color)


def _object(t: _Table, names: list[str], base: Path) -> Shape:
    kind = t.string("kind")
    if kind not in KINDS:
        raise t.error("kind", f"must be one of {', '.join(KINDS)}, not {kind!r}")
    mat = _material_index(t, "material", names)
    tangent = t.vector("tangent", 3, [1.0, 0.0, 0.0])
    t.string("name", "")
    t.done(_OBJECT_KEYS + _KEYS[kind])
    try:
        shape = _BUILDERS[kind](t, mat, tangent, names, base)
    except InputError as exc:
        if isinstance(exc, SceneError):
            raise
        raise SceneError(f"{t.path}: {t.where} ({kind}): {exc}") from None
    return shape


def _material_index(t: _Table, key: str, names: list[str]) -> int:
    name = t.string(key)
    if name not in names:
        raise t.error(key, f"names no material: {name!r} (materials: {', '.join(names)})")
    return names.index(name)


def _plane(t: _Table, mat, tangent, names, base) -> Plane:
    size = tuple(t.vector("size", 2)) if "size" in t.data else None
    radius = t.number("radius", positive=True) if "radius" in t.data else None
    return Plane(t.vector("center", 3), t.vector("normal", 3, [0.0, 0.0, -1.0]), mat, size,
                 radius, tangent)


def _sphere(t: _Table, mat, tangent, names, base) -> Sphere:
    return Sphere(t.vector("center", 3), t.number("radius", positive=True), mat, tangent)


def _file(t: _Table, base: Path) -> Path:
    p = Path(t.string("file"))
    p = p if p.is_absolute() else base / p
    if not p.is_file():
        raise t.error("file", f"names a missing file: {p}")
    return p


def _heightfield(t: _Table, mat, tangent, names, base) -> HeightField:
    size = tuple(t.vector("size", 2)) if "size" in t.data else None
    radius = t.number("radius", positive=True) if "radius" in t.data else None
    if (size is None) == (radius is None):
        raise t.error("size", "or radius: give exactly one")
    if ("file" in t.data) == ("relief" in t.data):
        raise t.error("relief", "or file: give exactly one")
    if "file" in t.data:
        path = _file(t, base)
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise t.error("file", f"is not a readable .npy array: {exc}") from None
        relief = ArrayRelief(data, size if size is not None else (2 * radius, 2 * radius))
    else:
        terms = t.raw("relief")
        if not isinstance(terms, list) or not all(isinstance(x, dict) for x in terms):
            raise t.error("relief", f"must be an array of tables, not {terms!r}")
        relief = ProceduralRelief(tuple(terms))
    mat2 = _material_index(t, "material2", names) if "material2" in t.data else None
    return HeightField(relief, t.number("z_base"), mat, tuple(t.vector("center", 2, [0.0, 0.0])),
                       size, radius, t.number("scale", 1.0), mat2, t.number("level2", 0.5), tangent)


def _blob(t: _Table, mat, tangent, names, base) -> Blob:
    balls = t.raw("balls")
    rows_ok = isinstance(balls, list) and all(isinstance(b, list) and len(b) == 5 and all(
        isinstance(x, int | float) and not isinstance(x, bool) and abs(x) <= MAX_VALUE for x in b)
        for b in balls)
    if not (rows_ok and balls):
        raise t.error("balls", f"must be a list of [cx, cy, cz, sigma, weight] numbers in [-{MAX_VALUE:g}, "
                               f"{MAX_VALUE:g}], not {str(balls)[:80]}")
    blob = Blob(np.array(balls, dtype=np.float64), t.number("threshold", 0.5, positive=True),
                mat, tangent)
    if "z_min" in t.data:
        z_min = t.number("z_min", positive=True)
        blob = blob.shifted(z_min - blob.z_range()[0])
    return blob


def _mesh(t: _Table, mat, tangent, names, base) -> Mesh:
    v, f, n, nf = read_obj(_file(t, base))
    s = t.raw("scale", 1.0)
    scale = t.vector("scale", 3) if isinstance(s, list) else np.full(3, t.number("scale", 1.0))
    if np.any(scale == 0):
        raise t.error("scale", f"must be non-zero, not {scale.tolist()}")
    v = v * scale + t.vector("translate", 3, [0.0, 0.0, 0.0])
    if n is not None:
        n = n / scale  # normals transform by the inverse transpose
    if np.prod(np.sign(scale)) < 0:
        f, nf = f[:, ::-1], (nf[:, ::-1] if nf is not None else None)  # a mirror flips winding
    return Mesh(v, f, mat, n, nf, tangent)


_BUILDERS = {"plane": _plane, "sphere": _sphere, "heightfield": _heightfield, "blob": _blob,
             "mesh": _mesh}
_KEYS = {
    "top": ("name", "description", "i_max", "i_max_rule", "channels", "shadows", "camera", "grid",
            "materials", "objects"),
    "camera": ("width", "height", "fov_deg", "fx", "fy", "cx", "cy", "position", "look_at", "down",
               "R"),
    "grid": ("q", "r", "spacing"),
    "material": ("name", "color", "brdf"),
    "plane": ("center", "normal", "size", "radius"),
    "sphere": ("center", "radius"),
    "heightfield": ("z_base", "center", "size", "radius", "scale", "relief", "file", "material2",
                    "level2"),
    "blob": ("balls", "threshold", "z_min"),
    "mesh": ("file", "scale", "translate"),
}
_OBJECT_KEYS = ("kind", "material", "tangent", "name")

__all__ = ["GBuffer", "Material", "Scene", "SceneError", "cast", "gbuffer", "list_presets",
           "load_scene", "scene_path"]
