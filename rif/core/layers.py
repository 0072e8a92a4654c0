"""Depth layers (paper Sec. 5.1): the one module that owns them.

It owns the layer table (:class:`LayerTable`, shared by relighting and depth
recovery), the two table builders (:func:`eq7_table`, the paper's layers from Eq. (7);
:func:`even_table`, equal layers), the per-pixel layer-index map (:class:`LayeredDepth`)
and its conversion back to depth (:func:`representative_depth`), and the one ``auto``
rule (:func:`auto_layer_table`, used by ``rif relight --layers auto`` and the viewer's
depth mode alike). The formulas (Eq. (5)-(7), ``kappa``) are ``rif.theory.offplane``'s.

A relight of off-plane or directional lights needs each pixel's depth ``a`` along its
ray. Depth layers store it in a few bits: a small integer *layer-index map* (uint8,
uint16 past 254 layers) plus one *layer table* shared by every pixel. Each pixel is
relit from its layer's representative depth, which keeps the off-plane error within
``eps`` (Eq. (5), App. E) when the table comes from Eq. (6)/(7).

The table is in *radiometric* depth ``a_hat = kappa(cos phi) z`` (``rif.theory.offplane.kappa``), which
depends on the pixel's ray through ``cos phi = V_z``: one table serves every ray, and
each pixel converts its layer's representative ``a_hat_rep`` back to distance along its
own ray, ``z = a_hat_rep / kappa(cos phi)``, ``a = (z - C_z) / cos phi`` (``z = a cos phi + C_z``).
The shader knows each pixel's ray, so it does the same conversion from the table and
the index (``shaders/include/offplane.glsl``); :func:`representative_depth`
is the float64 reference of it. A ``z``-space table (``space="z"``, e.g. from
``rif depth``) has ``kappa = 1``.

Modes (``rif relight --layers``):

- ``exact``: no quantisation, the float depth itself is used (and uploaded as R32F);
- ``auto``: the paper's layers, Eq. (7) from the nearest radiometric depth of the field,
  ``a_hat_0 = kappa(cos_min) z_min``, until a layer reaches infinity (``a_hat >= 0.3441``,
  the "infinity depth") or holds the farthest pixel, for B0/B1 of the scene's materials
  (or ``--brdf``; default Lambertian ``rho = 1/pi``) at ``--tolerance`` greylevels of
  ``I_max``, views from the field's own rays;
- ``N``: ``N`` layers uniform in radiometric depth over the field's range, represented
  by their midpoints.

What the auto layers guarantee: the error that relighting from the representative depth
adds is at most ``I * eps`` for a point light of intensity ``I`` anywhere behind the qr
plane (Eq. (5), App. C and E, which assume unit sample lights and ``L_z < 0``). They do not
bound directional lights: a directional light is a point light receding with its
intensity growing like distance^2, and its gain ``s^2 = (A_z / w_z)^2`` makes a depth
error ``dz`` a relative error of about ``2 dz / z`` (on ``lambert-sphere`` the infinite
last layer gives ~100 greylevels where exact depth gives 13). Nor lights in front of the
plane. ``rif relight`` says so when it layers depth for such lights.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from rif.numbers import NumberError, parse_integer
from rif.core.field import Camera, Field
from rif.core.metrics import DEFAULT_TOLERANCE
from rif.core.relight import depth_along_rays
from rif.errors import InputError
from rif.theory.brdf import BRDF, Lambert, parse_brdf
from rif.theory.offplane import MAX_EQ7_LAYERS, DepthLayerError, depth_layers, eps_tilde, kappa

SPACES = ("z", "radiometric")
DEFAULT_BRDF = "lambert"  # rho = 1/pi, the largest energy-conserving Lambertian albedo
# The most layers a table may have: a uint16 index (65535 is "no depth") and a table
# texture row far below every GL's GL_MAX_TEXTURE_SIZE; grazing rays need ~1/(4 a_hat_0^2).
MAX_LAYERS = 4096


class LayerModeError(InputError):
    """A layer mode, table or depth map that cannot be quantised; the message says why."""


@dataclass(frozen=True, eq=False)
class LayerTable:
    """A table of depth layers, shared by every pixel.

    Attributes
    ----------
    boundaries : float64 ``(K+1,)``, increasing; layer ``k`` is
        ``[boundaries[k], boundaries[k+1])``. The last may be ``inf``.
    representatives : float64 ``(K,)``, the depth each layer stands for.
    space : ``"z"`` (distance to the qr plane, plane-parallel layers) or
        ``"radiometric"`` (the paper's ``a_hat = kappa(cos_phi) * z``).
    eps_tilde, b0, b1 : radiometric coefficients of ``rif.theory.offplane.kappa``.
    source : how the table was made, for reports.
    """

    boundaries: np.ndarray
    representatives: np.ndarray
    space: str = "z"
    eps_tilde: float = 1.0
    b0: float = 0.0
    b1: float = 0.0
    source: str = ""

    def __post_init__(self) -> None:
        bnd = np.asarray(self.boundaries, np.float64)
        rep = np.asarray(self.representatives, np.float64)
        if self.space not in SPACES:
            raise LayerModeError(f"depth layer space must be one of {SPACES}, not {self.space!r}")
        if bnd.ndim != 1 or bnd.size < 2 or rep.shape != (bnd.size - 1,):
            raise LayerModeError(f"depth layers need K+1 boundaries and K representatives, not "
                                 f"{bnd.shape} and {rep.shape}")
        if not (np.all(np.isfinite(bnd[:-1])) and np.all(np.diff(bnd) > 0) and bnd[0] > 0):
            raise LayerModeError(f"depth layer boundaries must be > 0 and increasing, "
                                 f"not {bnd.tolist()}")
        if not np.all((rep >= bnd[:-1]) & (rep <= bnd[1:]) & np.isfinite(rep)):
            raise LayerModeError("each depth layer's representative must lie inside its layer")
        object.__setattr__(self, "boundaries", bnd)
        object.__setattr__(self, "representatives", rep)

    @property
    def count(self) -> int:
        return int(self.representatives.size)

    def scale(self, cos_phi: np.ndarray) -> np.ndarray:
        """``a_hat / z`` per pixel: 1 for ``z`` layers, ``kappa(cos_phi)`` for radiometric."""
        if self.space == "z":
            return np.ones_like(np.asarray(cos_phi, np.float64))
        return kappa(cos_phi, self.eps_tilde, self.b0, self.b1)

    def layer_of(self, z: np.ndarray, cos_phi: np.ndarray) -> np.ndarray:
        """The layer holding depth ``z`` (to the qr plane) on a ray, int16; -1 outside."""
        v = np.asarray(z, np.float64) * self.scale(cos_phi)
        k = np.searchsorted(self.boundaries, v, side="right") - 1
        inside = np.isfinite(v) & (k >= 0) & (k < self.count)
        return np.where(inside, k, -1).astype(np.int16)

    def as_dict(self) -> dict:
        return {"space": self.space, "count": self.count, "source": self.source,
                "boundaries": self.boundaries.tolist(),
                "representatives": self.representatives.tolist(),
                "eps_tilde": self.eps_tilde, "b0": self.b0, "b1": self.b1}


def eq7_table(a_lo: float, a_hi: float, eps: float, b0: float, b1: float, *,
              max_layers: int = MAX_EQ7_LAYERS, source: str = "") -> LayerTable:
    """The paper's layers (Eq. (6)/(7)) in radiometric depth, from ``a_lo`` to the layer
    holding ``a_hi`` (``inf``: until a layer reaches infinity), for tolerance ``eps``
    (exposure) and B0, B1 (App. D). The last layer may be ``[a_hat_n, inf)``.

    Raises
    ------
    DepthLayerError : ``a_lo`` not > 0, or more than ``max_layers`` layers.
    """
    start, rep = depth_layers(a_lo, max_layers)
    end = np.append(start[1:], np.inf)
    n = max(1, int(np.searchsorted(start, a_hi, side="right")))
    bnd = np.append(start[:n], end[n - 1])
    return LayerTable(bnd, rep[:n], "radiometric", eps_tilde(eps), b0, b1, source=source)


def even_table(lo: float, hi: float, count: int, space: str = "z", *, eps: float = 0.0,
               b0: float = 0.0, b1: float = 0.0, source: str = "") -> LayerTable:
    """``count`` layers of equal thickness over ``[lo, hi]`` (in ``space``), each
    represented by its midpoint; ``eps``, B0, B1 give a radiometric table its ``kappa``."""
    bnd = np.linspace(lo, hi, int(count) + 1)
    coef = (eps_tilde(eps), b0, b1) if space == "radiometric" else (1.0, 0.0, 0.0)
    return LayerTable(bnd, 0.5 * (bnd[:-1] + bnd[1:]), space, *coef, source=source)


def representative_depth(table: LayerTable, layer: np.ndarray, camera: Camera) -> np.ndarray:
    """Each pixel's layer representative as distance along its ray, float64 ``(H, W)``.

    ``layer`` int ``(H, W)``, -1 where a pixel has no layer; the result is ``inf`` there,
    and where the representative is not in front of the camera along the ray (an
    unbounded layer). ``z = a_hat_rep / kappa(cos phi)``, ``a = (z - C_z) / cos phi``:
    the float64 reference of the shader's conversion (``offplane.glsl``).
    """
    cos_phi = camera.rays()[..., 2]
    layer = np.asarray(layer)
    k = np.maximum(layer, 0).astype(np.intp)
    z = table.representatives[k] / table.scale(cos_phi)
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (z - camera.C[2]) / cos_phi
    return np.where((layer >= 0) & np.isfinite(a) & (a > 0), a, np.inf)


@dataclass(frozen=True, eq=False)
class LayeredDepth:
    """Per-pixel depth as layer indices into one table.

    Attributes
    ----------
    index : uint8 or uint16 ``(H, W)``; ``no_layer`` (the dtype's largest value) where a
        pixel has no depth (not covered, or depth missing).
    table : the layer table, radiometric or ``z`` space.
    camera : the field's camera (the rays that convert ``a_hat`` to ``a``).
    source : how the table was made (B0, B1, eps, views), for reports.
    """

    index: np.ndarray
    table: LayerTable
    camera: Camera
    source: str = ""

    def __post_init__(self) -> None:
        idx = np.asarray(self.index)
        if idx.dtype not in (np.uint8, np.uint16):
            raise LayerModeError(f"layer index map must be uint8 or uint16, not {idx.dtype}")
        if idx.shape != (self.camera.height, self.camera.width):
            raise LayerModeError(f"layer index map must have shape "
                                 f"{(self.camera.height, self.camera.width)}, not {idx.shape}")
        if self.table.count >= np.iinfo(idx.dtype).max:
            raise LayerModeError(f"{self.table.count} layers do not fit a {idx.dtype} index")
        used = idx[idx != np.iinfo(idx.dtype).max]
        if used.size and int(used.max()) >= self.table.count:
            raise LayerModeError(f"layer index {int(used.max())} beyond the table's "
                                 f"{self.table.count} layers")

    @property
    def no_layer(self) -> int:
        return int(np.iinfo(self.index.dtype).max)

    @property
    def count(self) -> int:
        return self.table.count

    @property
    def valid(self) -> np.ndarray:
        """Pixels with a layer, bool ``(H, W)``."""
        return self.index != self.no_layer

    def representative_depth(self) -> np.ndarray:
        """Each pixel's layer representative as distance along its ray, float64 ``(H, W)``;
        ``inf`` where it has no layer (:func:`representative_depth`)."""
        layer = np.where(self.valid, self.index.astype(np.int64), -1)
        return representative_depth(self.table, layer, self.camera)

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        """The representative depth: lets ``rif.core.relight.relight(depth=layered)`` take it."""
        a = self.representative_depth()
        return a if dtype is None else a.astype(dtype)

    def summary(self) -> dict:
        """JSON-ready figures: layer count, pixels per layer, the table's range."""
        counts = np.bincount(self.index[self.valid].ravel(), minlength=self.count)
        return {"layers": self.count, "space": self.table.space,
                "index_dtype": str(self.index.dtype), "source": self.source,
                "layers_used": int(np.count_nonzero(counts)),
                "pixels_per_layer": counts.tolist(),
                "a_hat_rep": self.table.representatives.tolist(),
                "last_layer_infinite": bool(not math.isfinite(self.table.boundaries[-1]))}


def parse_layers(text: str | int) -> str | int:
    """``"auto"``, ``"exact"`` or a layer count ``N >= 1`` (``rif relight --layers``)."""
    if isinstance(text, int) and not isinstance(text, bool):
        n = text
    else:
        word = str(text).strip().lower()
        if word in ("auto", "exact"):
            return word
        try:
            n = parse_integer(word, "--layers")
        except NumberError:
            n = 0
    if not 1 <= n <= MAX_LAYERS:
        raise LayerModeError(f"--layers must be 'auto', 'exact' or a count N in [1, {MAX_LAYERS}], "
                             f"not {text!r}")
    return n


def pixel_geometry(field: Field, depth: np.ndarray | None = None):
    """``(a, z, cos_phi, valid)`` of every pixel: depth along the ray, depth from the qr
    plane, ``V_z``, all float64 ``(H, W)``, and which pixels have a usable depth (finite,
    ``> 0``, covered) — exactly ``rif.core.relight.surface_points``' rule."""
    a, valid = depth_along_rays(field, depth)
    cos_phi = field.camera.rays()[..., 2]
    z = field.camera.C[2] + a * cos_phi
    a = np.asarray(field.depth if depth is None else depth, np.float64)
    return a, z, cos_phi, valid


def _radiometric(field: Field, depth, b0: float, b1: float, eps: float):
    """The radiometric depth ``a_hat`` and ``cos phi`` of every valid pixel."""
    _, z, cos_phi, valid = pixel_geometry(field, depth)
    if not valid.any():
        raise LayerModeError("no pixel has a depth to quantise (all missing or uncovered)")
    c = cos_phi[valid]
    if np.any(c <= 0) or np.any(z[valid] <= 0):
        raise LayerModeError(
            "radiometric depth layers need every seen point in front of the qr plane (z > 0) "
            "on a ray towards +z (cos phi > 0); use --layers exact")
    return kappa(c, eps_tilde(eps), b0, b1) * z[valid], c


def auto_table(field: Field, b0: float, b1: float, eps: float, depth=None,
               max_layers: int = MAX_LAYERS) -> LayerTable:
    """The paper's layers (Eq. (6)/(7)) from the field's nearest radiometric depth to the
    layer holding its farthest (the last may reach infinity: ``[a_hat_n, inf)``).

    Raises
    ------
    LayerModeError : more than ``max_layers`` layers (rays with ``cos phi << 1`` or a
        tolerance far below the field's exposure): give a count or use exact depth.
    """
    a_hat, c = _radiometric(field, depth, b0, b1, eps)
    a0, top = float(a_hat.min()), float(a_hat.max())
    try:
        return eq7_table(a0, top, eps, b0, b1, max_layers=max_layers,
                         source=f"Eq. (6)/(7): eps {eps:.4g}, B0 {b0:.4g}, B1 {b1:.4g}, "
                                f"a_hat from {a0:.4g} (cos phi >= {float(c.min()):.4g})")
    except DepthLayerError as exc:
        raise LayerModeError(
            f"--layers auto: {exc}; the smallest cos phi is {float(c.min()):.3g} — give a "
            f"layer count (--layers N) or --layers exact") from None


def uniform_table(field: Field, count: int, b0: float, b1: float, eps: float,
                  depth=None) -> LayerTable:
    """``count`` layers of equal thickness in radiometric depth over the field's range,
    each represented by its midpoint."""
    a_hat, _ = _radiometric(field, depth, b0, b1, eps)
    lo, hi = float(a_hat.min()), float(a_hat.max())
    hi = max(hi, lo * (1 + 1e-9))  # one depth (a single pixel): a thin layer around it
    return even_table(lo, hi, count, "radiometric", eps=eps, b0=b0, b1=b1,
                      source=f"{count} layers uniform in a_hat over [{lo:.4g}, {hi:.4g}]")


def quantise(field: Field, table: LayerTable, depth=None, source: str = "") -> LayeredDepth:
    """Each valid pixel's layer in ``table`` (below the first layer: the first; beyond
    the table's end: the last, the "table end"), as a uint8/uint16 index map."""
    if table.count > MAX_LAYERS:
        raise LayerModeError(f"a layer table of {table.count} layers is over {MAX_LAYERS}")
    _, z, cos_phi, valid = pixel_geometry(field, depth)
    a_hat = z * table.scale(cos_phi)
    k = np.searchsorted(table.boundaries, np.where(valid, a_hat, 0.0), side="right") - 1
    k = np.clip(k, 0, table.count - 1)
    dtype = np.uint8 if table.count < np.iinfo(np.uint8).max else np.uint16
    index = np.where(valid, k, np.iinfo(dtype).max).astype(dtype)
    return LayeredDepth(index, table, field.camera, source or table.source)


# --------------------------------------------------------------------------- B0, B1

_BOUNDS_CACHE: dict = {}


def _views(field: Field, valid: np.ndarray):
    from rif.theory.phi import ViewCone

    return ViewCone.from_directions(-field.camera.rays()[valid])


def material_bounds(field: Field, brdf: str | BRDF | None = None, depth=None,
                    numeric: bool = True) -> tuple[float, float, str]:
    """``(B0, B1, where)`` for the auto layers: the largest over the materials.

    Materials: ``brdf`` (a BRDF or spec) if given; else the scene the field was
    synthesised from (``meta["source"]`` / ``meta["scene"]``), each scaled by its colour's
    largest channel; else Lambertian ``rho = 1/pi`` (``where`` says so). ``numeric``: the
    certified search (``rif.theory.sampling.search``) at the field's ``z_min`` over the views its
    rays produce (what ``rif bound`` uses for layers), else App. D's analytic bounds.
    """
    from rif.theory.sampling import b0_b1_analytic, search

    mats, where = _materials(field, brdf)
    _, z, _, valid = pixel_geometry(field, depth)
    z_min = float(z[valid].min()) if valid.any() else 1.0
    views = _views(field, valid) if valid.any() else None
    b0 = b1 = 0.0
    for model, scale in mats:
        vkey = None if views is None else (tuple(np.round(views.axis, 9)),
                                           round(views.half_angle, 9))
        key = (model.spec(), numeric, round(z_min, 9), vkey)
        if key not in _BOUNDS_CACHE:
            if numeric:
                r0, _ = search(model, z_min, "b0", views)
                r1, _ = search(model, z_min, "b1", views)
                _BOUNDS_CACHE[key] = (r0.value, r1.value)
            else:
                _BOUNDS_CACHE[key] = b0_b1_analytic(model)
        m0, m1 = _BOUNDS_CACHE[key]
        b0, b1 = max(b0, scale * m0), max(b1, scale * m1)
    if not (math.isfinite(b0) and math.isfinite(b1) and b1 > 0):
        raise LayerModeError(f"B0 = {b0:g}, B1 = {b1:g} for {where}: no finite auto layers; "
                             "give --layers N or exact")
    return b0, b1, where


def _materials(field: Field, brdf) -> tuple[Sequence[tuple[BRDF, float]], str]:
    if brdf is not None:
        model = parse_brdf(brdf) if isinstance(brdf, str) else brdf
        return [(model, 1.0)], f"BRDF {model.spec()}"
    scene = _scene_of(field)
    if scene is not None:
        c = field.shape[2]
        return ([(m.brdf, float(m.factor(c).max())) for m in scene.materials],
                f"scene {scene.name!r}'s materials")
    return [(Lambert(1 / math.pi), 1.0)], "Lambertian rho = 1/pi (no scene or --brdf given)"


def _scene_of(field: Field):
    from rif.scenes.scene import load_scene

    for key in ("source", "scene"):
        name = field.meta.get(key)
        if name:
            try:
                return load_scene(name)
            except InputError:
                continue
    return None


# --------------------------------------------------------------------------- the modes


def layer_table(field: Field, layers: str | int = "auto", *, depth=None,
                brdf: str | BRDF | None = None, tolerance: float = DEFAULT_TOLERANCE,
                max_layers: int = MAX_LAYERS, numeric: bool = True) -> LayerTable:
    """The layer table of ``field`` for mode ``"auto"`` or a count ``N`` (module
    docstring): B0/B1 from :func:`material_bounds`, the tolerance ``tolerance``
    greylevels of the field's ``I_max``, the range from its pixels' depth. The one rule
    behind ``rif relight --layers`` and the viewer's depth mode."""
    from rif.theory.sampling import eps_from_tolerance

    mode = parse_layers(layers)
    if mode == "exact":
        raise LayerModeError("--layers exact has no layer table")
    b0, b1, where = material_bounds(field, brdf, depth, numeric)
    eps = eps_from_tolerance(tolerance, field.i_max)
    if mode == "auto":
        table = auto_table(field, b0, b1, eps, depth, max_layers)
    else:
        table = uniform_table(field, int(mode), b0, b1, eps, depth)
    return replace(table, source=f"{table.source}; B0/B1 from {where}")


def layer_depth(field: Field, layers: str | int = "exact", *, depth=None,
                brdf: str | BRDF | None = None, tolerance: float = DEFAULT_TOLERANCE,
                max_layers: int = MAX_LAYERS, numeric: bool = True
                ) -> np.ndarray | LayeredDepth:
    """The depth a relight of ``field`` uses under ``layers`` (module docstring).

    Returns the float depth ``(H, W)`` for ``"exact"`` (``depth`` or the field's own), a
    :class:`LayeredDepth` for ``"auto"`` and ``N`` (the table of :func:`layer_table`).
    Both relighters take either as ``depth=``: NumPy through the representative depth,
    GL as index map + table.
    """
    mode = parse_layers(layers)
    a, _, _, _ = pixel_geometry(field, depth)
    if mode == "exact":
        return a if depth is not None else field.depth
    table = layer_table(field, mode, depth=depth, brdf=brdf, tolerance=tolerance,
                        max_layers=max_layers, numeric=numeric)
    return quantise(field, table, depth, source=table.source)


__all__ = [
    "DEFAULT_BRDF", "MAX_LAYERS", "SPACES", "LayerModeError", "LayerTable", "LayeredDepth",
    "auto_table", "eq7_table", "even_table", "layer_depth", "layer_table", "material_bounds",
    "parse_layers", "pixel_geometry", "quantise", "representative_depth", "uniform_table",
]
