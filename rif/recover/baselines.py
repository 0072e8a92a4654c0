"""Baselines people already use on such captures: PTM and HSH, fitted per pixel.

Both models are fitted by least squares, per pixel, to the field's own samples and
evaluated at novel lights, so the benchmark can set them beside the RIF relighters.
Each is a per-pixel dot product of a coefficient vector with a light-dependent
weight vector (the basis evaluated at the light's direction): a GLSL shader reads the
coefficients from a texture and computes the same weights (same names: ``ptm_basis``,
``hsh_basis``, ``to_local``, ``light_weights``).

Models (``MODELS``)
-------------------
``ptm-rgb``  Polynomial texture map (Malzbender, Gelb, Wolters, "Polynomial Texture
    Maps", SIGGRAPH 2001): per channel ``L = a0 lu^2 + a1 lv^2 + a2 lu lv + a3 lu +
    a4 lv + a5``, ``(lu, lv)`` the projection of the unit light direction.
``ptm-lrgb`` The PTM paper's LRGB variant: the same biquadratic fitted to the
    luminance ``Y = (R + G + B) / 3`` (the channel *mean*, not Rec.709 luma: a field's
    channels need not be sRGB primaries, and with the mean the chroma averages to 1),
    plus a per-pixel unscaled colour ``chroma`` (C,) so that ``colour = chroma * L``.
    ``chroma`` is the least-squares scale of each channel against the fitted
    luminance at the training lights; its channel mean is 1 (up to the ridge) since the
    residual of a least-squares fit is orthogonal to the fit. One channel: chroma = 1,
    so LRGB = RGB.
``hsh2``, ``hsh3`` Hemispherical harmonics of order 2 and 3 (4 and 9 terms, see
    ``hsh_basis``), per channel.

Directions, frame, intensity
----------------------------
The models assume directional light. Each training sample needs a direction per
pixel: ``direction_mode="per-pixel"`` takes it from the pixel's surface point
``A = C + depth * ray`` (field depth needed; pixels without a finite positive depth, or
off the mask, fall back to the centre); ``"centre"`` from one object centre for every
pixel (``centre=`` a 3-vector; default the centroid of the covered surface points when
there is depth, else the point at ``centre_depth`` on the optical axis).

Local frame (``LOCAL_FROM_WORLD``): ``u = +x``, ``v = -y``, ``w = -z``. The lights lie
at ``z <= A_z``, towards ``-z`` from the scene, so they are on the ``+w`` side; ``v = -y``
points up in the image (the usual RTI ``lv``) and keeps the frame right-handed.
Lights with ``w <= 0`` (on or behind the plane ``z = A_z`` through the point) are
excluded from both fits and contribute 0 when evaluated, as in ``rif.core.relight``; HSH is
only defined on the hemisphere anyway.

Intensity: a sample is ``E = Phi(l) / d^2`` for a unit point light at distance ``d``.
The models fit the irradiance-normalised ``E * d^2`` (per-pixel ``d`` in per-pixel mode,
the centre's in centre mode), as RTI does by assuming a constant light distance, and
are evaluated as ``model(l) * I / d^2`` for a point light (``d`` from the same point)
and ``model(w) * E_dir`` for a directional light.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rif.errors import InputError
from rif.core.directional import coords_direction
from rif.core.field import Field
from rif.core.lights import DirectionalLight, Light, PointLight, intensity_for_channels
from rif.core.relight import surface_points

MODELS = ("ptm-rgb", "ptm-lrgb", "hsh2", "hsh3")
TERMS = {"ptm-rgb": 6, "ptm-lrgb": 6, "hsh2": 4, "hsh3": 9}
DIRECTION_MODES = ("per-pixel", "centre")
# World -> PTM/HSH frame: u = +x, v = -y, w = -z (right-handed; lights on the +w side).
LOCAL_FROM_WORLD = np.diag([1.0, -1.0, -1.0])
# Ridge added to each normal matrix, relative to its diagonal (Marquardt scaling): it
# makes the K x K solve defined where a pixel's usable lights do not span the basis (all
# below the horizon, or too few), while moving a well-posed solution by about
# RIDGE * cond(G) relative -- 1e-6 for cond(G) = 1e6, below float32 storage (6e-8 ulp) for
# any grid the benchmark uses.
RIDGE = 1e-12
# Bytes of float64 scratch per pixel chunk (design matrices of n_pixels x n_lights x K):
# bounds memory for large fields; ~2 MiB keeps a chunk in cache (measured 2x faster than 32).
CHUNK_BYTES = 1 << 21


class BaselineError(InputError):
    """A baseline fit that cannot be made as asked; the message says why."""


def to_local(vectors: np.ndarray) -> np.ndarray:
    """World vectors ``(..., 3)`` in the PTM/HSH frame ``(u, v, w) = (x, -y, -z)``."""
    return np.asarray(vectors, np.float64) @ LOCAL_FROM_WORLD.T


def _unit(d: np.ndarray) -> np.ndarray:
    d = np.asarray(d, np.float64)
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    return np.divide(d, n, out=np.zeros_like(d), where=n > 0)


def ptm_basis(directions: np.ndarray) -> np.ndarray:
    """PTM weights ``[lu^2, lv^2, lu lv, lu, lv, 1]`` of local directions.

    ``directions`` float ``(..., 3)`` in the local frame (normalised here);
    returns float64 ``(..., 6)`` in the order of the coefficients ``a0..a5``.
    """
    d = _unit(directions)
    u, v = d[..., 0], d[..., 1]
    return np.stack([u * u, v * v, u * v, u, v, np.ones_like(u)], axis=-1)


def _hsh_norm(l: int, m: int) -> float:
    """``K_l^m`` of Gautron et al. (2004), times sqrt(2) for m != 0 (real form)."""
    a = abs(m)
    k = math.sqrt((2 * l + 1) / (2 * math.pi) * math.factorial(l - a) / math.factorial(l + a))
    return k * (math.sqrt(2.0) if m else 1.0)


def hsh_basis(directions: np.ndarray, order: int) -> np.ndarray:
    """Real hemispherical harmonics of ``order`` 2 or 3 (``order**2`` terms).

    Gautron, Krivanek, Pattanaik, Bouatouch, "A Novel Hemispherical Basis for Accurate
    and Efficient Rendering", EGSR 2004: associated Legendre functions shifted to the
    hemisphere. With ``x = cos(theta) = w``, ``t = 2x - 1`` and ``phi`` the azimuth,
    ``H_l^m = K_l^m * P_l^|m|(t) * T_m(phi)`` with ``T_m = sqrt2 cos(m phi)`` (m > 0),
    ``1`` (m = 0), ``sqrt2 sin(|m| phi)`` (m < 0), and
    ``K_l^m = sqrt((2l+1)/(2 pi) * (l-|m|)!/(l+|m|)!)``: orthonormal over the hemisphere
    ``w >= 0``. No Condon-Shortley phase: ``P_1^1(t) = sqrt(1-t^2)``,
    ``P_2^1 = 3t sqrt(1-t^2)``, ``P_2^2 = 3(1-t^2)``. Using ``1-t^2 = 4w(1-w)`` and
    ``sin^2(theta) = (1-w)(1+w)``, with ``g = sqrt(w/(1+w))`` the terms are (no
    singularity at the pole)::

        l=0:        H00  = 1/sqrt(2 pi)
        l=1: m=-1:  H1-1 = sqrt(3/(2 pi)) * 2 v g
             m= 0:  H10  = sqrt(3/(2 pi)) * t
             m= 1:  H11  = sqrt(3/(2 pi)) * 2 u g
        l=2: m=-2:  H2-2 = sqrt(5/(24 pi)) * 24 w u v / (1+w)
             m=-1:  H2-1 = sqrt(5/(6 pi)) * 6 t v g
             m= 0:  H20  = sqrt(5/(2 pi)) * (3 t^2 - 1) / 2
             m= 1:  H21  = sqrt(5/(6 pi)) * 6 t u g
             m= 2:  H22  = sqrt(5/(24 pi)) * 12 w (u^2 - v^2) / (1+w)

    Term index ``l^2 + l + m``. ``directions`` float ``(..., 3)`` local frame (normalised
    here; ``w`` clipped to [0, 1] so below-horizon input stays finite -- callers exclude
    it); returns float64 ``(..., order**2)``.
    """
    if order not in (2, 3):
        raise BaselineError(f"HSH order must be 2 or 3, not {order}")
    d = _unit(directions)
    u, v, w = d[..., 0], d[..., 1], np.clip(d[..., 2], 0.0, 1.0)
    g = np.sqrt(w / (1.0 + w))
    t = 2.0 * w - 1.0
    terms = [
        np.full_like(w, _hsh_norm(0, 0)),
        _hsh_norm(1, -1) * 2 * v * g,
        _hsh_norm(1, 0) * t,
        _hsh_norm(1, 1) * 2 * u * g,
    ]
    if order == 3:
        terms += [
            _hsh_norm(2, -2) * 24 * w * u * v / (1 + w),
            _hsh_norm(2, -1) * 6 * t * v * g,
            _hsh_norm(2, 0) * (3 * t * t - 1) / 2,
            _hsh_norm(2, 1) * 6 * t * u * g,
            _hsh_norm(2, 2) * 12 * w * (u * u - v * v) / (1 + w),
        ]
    return np.stack(terms, axis=-1)


def basis(model: str, directions: np.ndarray) -> np.ndarray:
    """The weight vector of ``model`` at local ``directions`` ``(..., 3)``: ``(..., K)``."""
    _check_model(model)
    if model.startswith("ptm"):
        return ptm_basis(directions)
    return hsh_basis(directions, int(model[3:]))


def _check_model(model: str) -> None:
    if model not in MODELS:
        raise BaselineError(f"baseline model must be one of {MODELS}, not {model!r}")


def local_light_vectors(lights: np.ndarray, points: np.ndarray):
    """Local directions, squared distances and usability of point lights seen from points.

    ``lights`` float ``(L, 3)`` world; ``points`` ``(..., 3)`` world. Returns
    ``(local (..., L, 3) unnormalised, d2 (..., L), use (..., L) bool)``, ``use`` False where
    the light is below the point's horizon (``w <= 0``) or at the point (``d = 0``).
    """
    vec = np.asarray(lights, np.float64) - np.asarray(points, np.float64)[..., None, :]
    d2 = np.einsum("...i,...i->...", vec, vec)
    local = to_local(vec)
    return local, d2, (d2 > 0) & (local[..., 2] > 0)


def _design(model: str, lights: np.ndarray, points: np.ndarray):
    """Design matrix and irradiance scales of the sample ``lights`` seen from ``points``.

    ``lights`` ``(L, 3)``; ``points`` ``(n, 3)`` or ``(3,)``. Returns ``B`` float64
    ``(n, L, K)`` (or ``(L, K)``) with rows zeroed where the light is unusable, and
    ``d^2`` ``(n, L)`` (or ``(L,)``), 0 there too.
    """
    if points is None:  # a directional capture: ``lights`` are unit world directions
        local = to_local(lights)
        d2, use = np.ones(len(local)), local[..., 2] > 0
    else:
        local, d2, use = local_light_vectors(lights, points)
    return basis(model, local) * use[..., None], np.where(use, d2, 0.0)


def _solve(gram: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Ridge-regularised normal equations ``(G + RIDGE diag G) x = rhs``.

    ``gram`` ``(..., K, K)``; ``rhs`` ``(..., K, C)``. A basis function no usable light
    touches (zero diagonal) gets a unit diagonal, so its coefficient is 0.
    """
    diag = np.diagonal(gram, axis1=-2, axis2=-1)
    reg = gram + (RIDGE * diag + (diag == 0))[..., None] * np.eye(gram.shape[-1])
    return np.linalg.solve(reg, rhs)


def _chroma(b: np.ndarray, y: np.ndarray, coef_l: np.ndarray) -> np.ndarray:
    """Least-squares per-channel scale of ``y`` ``(n, L, C)`` against the fitted luminance."""
    fitted = (b @ coef_l[..., None])[..., 0] if b.ndim == 3 else coef_l @ b.T  # (n, L)
    den = np.einsum("nl,nl->n", fitted, fitted)
    num = np.einsum("nlc,nl->nc", y, fitted)
    return np.where(den[:, None] > 0, num / np.where(den > 0, den, 1.0)[:, None], 1.0)


def _fit_chunk(model: str, lights: np.ndarray, points: np.ndarray, samples: np.ndarray):
    """Fit pixels of one chunk. ``samples`` float ``(L, n, C)``; ``points`` ``(n, 3)``
    (per pixel) or ``(3,)`` (centre). Returns ``(coef (n, K, C') , chroma (n, C) | None)``."""
    b, d2 = _design(model, lights, points)
    y = np.moveaxis(samples, 0, 1).astype(np.float64)  # (n, L, C)
    y *= d2[..., None]
    lrgb = model == "ptm-lrgb"
    target = y.mean(axis=-1, keepdims=True) if lrgb else y
    bt = np.swapaxes(b, -1, -2)  # matmul (batched BLAS), several times faster than einsum here
    gram = bt @ b
    rhs = bt @ target  # (n, K, C)
    if gram.ndim == 2:  # centre mode: one shared normal matrix, one inverse
        coef = np.einsum("kj,njc->nkc", _solve(gram, np.eye(gram.shape[0])), rhs)
    else:
        coef = _solve(gram, rhs)
    if not lrgb:
        return coef, None
    c = y.shape[-1]
    chroma = _chroma(b, y, coef[..., 0]) if c > 1 else np.ones((y.shape[0], 1))
    return coef, chroma


@dataclass(frozen=True, eq=False)
class BaselineFit:
    """A PTM or HSH model fitted per pixel.

    Attributes
    ----------
    model : one of ``MODELS``.
    coefficients : float32 ``(H, W, C, K)``, or ``(H, W, K)`` luminance coefficients
        for ``ptm-lrgb``; the value for a unit-irradiance light from local direction
        ``l`` is ``coefficients @ basis(l)``.
    chroma : float32 ``(H, W, C)`` (``ptm-lrgb``; ``colour = chroma * L``), else None.
    direction_mode : ``"per-pixel"`` or ``"centre"``.
    centre : float64 ``(3,)`` world object centre (the fallback point in per-pixel mode).
    points : float64 ``(H, W, 3)`` world point each pixel's directions come from
        (per-pixel mode; the centre where ``own_point`` is False), else None.
    own_point : bool ``(H, W)``, where a pixel used its own surface point, else None.
    """

    model: str
    coefficients: np.ndarray
    chroma: np.ndarray | None
    direction_mode: str
    centre: np.ndarray
    points: np.ndarray | None = None
    own_point: np.ndarray | None = None

    @property
    def terms(self) -> int:
        """K, the number of basis functions."""
        return TERMS[self.model]

    @property
    def shape(self) -> tuple[int, int, int]:
        """Image shape ``(H, W, C)``."""
        h, w = self.coefficients.shape[:2]
        c = self.chroma.shape[-1] if self.chroma is not None else self.coefficients.shape[2]
        return h, w, c

    def basis(self, directions: np.ndarray) -> np.ndarray:
        """This model's weights at local directions ``(..., 3)``: float64 ``(..., K)``."""
        return basis(self.model, directions)

    def light_weights(self, light: Light) -> tuple[np.ndarray, np.ndarray]:
        """The weight vector and irradiance scale of one light (unit intensity).

        Returns ``(weights, scale)``: ``weights`` float64 ``(K,)`` (directional light, or
        centre mode) or ``(H, W, K)``; ``scale`` ``1/d^2`` for a point light (0 where the
        light is below the point's horizon, ``w <= 0``, or at the point), 1 for a
        directional light; shape ``()`` or ``(H, W)``.
        """
        if isinstance(light, DirectionalLight):
            return self.basis(to_local(light.direction)), np.asarray(1.0)
        if not isinstance(light, PointLight):
            raise BaselineError(f"baselines evaluate PointLight or DirectionalLight, not {light!r}")
        origin = self.points if self.points is not None else self.centre
        local, d2, use = local_light_vectors(np.asarray([light.position]), origin)
        scale = np.divide(1.0, d2[..., 0], out=np.zeros(d2.shape[:-1]), where=use[..., 0])
        return self.basis(local[..., 0, :]), scale

    def evaluate(self, lights: Light | Sequence[Light]) -> np.ndarray:
        """The image under ``lights`` (superposed), float64 ``(H, W, C)``."""
        if isinstance(lights, PointLight | DirectionalLight):
            lights = [lights]
        h, w, c = self.shape
        coef = self.coefficients.astype(np.float64)
        out = np.zeros((h, w, c))
        for light in lights:
            power = intensity_for_channels(light, c)
            weights, scale = self.light_weights(light)
            if weights.ndim == 1:
                value = coef @ weights
            else:
                sub = "hwk,hwk->hw" if coef.ndim == 3 else "hwck,hwk->hwc"
                value = np.einsum(sub, coef, weights)
            if self.chroma is not None:
                value = value[..., None] * self.chroma
            out += value * (np.asarray(scale)[..., None] * power)
        return out

    def storage_bytes(self, dtype: str | np.dtype = "float32") -> int:
        """Bytes of the coefficients (and chroma) stored as float16 or float32."""
        dt = np.dtype(dtype)
        if dt not in (np.float16, np.float32):
            raise BaselineError(f"baseline storage is float16 or float32, not {dt}")
        count = self.coefficients.size + (0 if self.chroma is None else self.chroma.size)
        return int(count * dt.itemsize)


def object_centre(field: Field, centre=None, centre_depth: float | None = None) -> np.ndarray:
    """The object centre, float64 ``(3,)``: ``centre`` if given; else the centroid of the
    covered surface points (field depth); else the point at ``centre_depth`` along the
    camera's optical axis."""
    if centre is not None:
        c = np.asarray(centre, np.float64)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise BaselineError(f"centre must be 3 finite numbers (x, y, z), not {centre!r}")
    elif field.depth is not None:
        points, valid = surface_points(field)
        if not valid.any():
            raise BaselineError(
                "the field's depth has no finite positive value on covered pixels; give centre="
            )
        c = points[valid].mean(axis=0)
    elif centre_depth is not None:
        if not (math.isfinite(centre_depth) and centre_depth > 0):
            raise BaselineError(f"centre_depth must be finite and > 0, not {centre_depth}")
        c = field.camera.C + centre_depth * field.camera.R[:, 2]
    else:
        raise BaselineError(
            "the field has no depth: give centre=(x, y, z) or centre_depth=a for the object centre"
        )
    if not c[2] > 0:
        raise BaselineError(
            f"object centre must lie in the scene (z > 0), not z = {c[2]:g}: every sample light "
            "would be below its horizon"
        )
    return c


def fit(
    field: Field,
    model: str,
    *,
    direction_mode: str = "per-pixel",
    centre=None,
    centre_depth: float | None = None,
) -> BaselineFit:
    """Fit ``model`` per pixel to ``field``'s samples by least squares.

    Parameters
    ----------
    field : the field; its samples ``(nr, nq, H, W, C)`` under the grid's unit lights.
    model : one of ``MODELS``.
    direction_mode : ``"per-pixel"`` (directions from each pixel's surface point; needs
        the field's depth) or ``"centre"`` (from one object centre).
    centre : world ``(3,)`` object centre; default see ``object_centre``.
    centre_depth : without depth or ``centre``, the centre's distance along the optical axis.

    Returns
    -------
    BaselineFit; lights with ``w <= 0`` for a pixel are left out of that pixel's fit.
    """
    _check_model(model)
    if direction_mode not in DIRECTION_MODES:
        raise BaselineError(
            f"direction_mode must be one of {DIRECTION_MODES}, not {direction_mode!r}"
        )
    if field.light_kind == "directional":
        return _fit_directional(field, model, centre, centre_depth)
    if direction_mode == "per-pixel" and field.depth is None:
        raise BaselineError(
            "direction_mode='per-pixel' needs the field's depth (Z channel); give one, or use "
            "direction_mode='centre' with centre=(x, y, z) or centre_depth=a"
        )
    c_pt = object_centre(field, centre, centre_depth)
    points = own = None
    if direction_mode == "per-pixel":
        a, own = surface_points(field)
        points = np.where(own[..., None], a, c_pt)
    lights = field.grid.positions().reshape(-1, 3)
    coef, chroma = _fit_pixels(field, model, lights, points, c_pt)
    return BaselineFit(model, coef, chroma, direction_mode, c_pt, points, own)


def capture_directions(field: Field) -> np.ndarray:
    """Unit world directions towards the lights of a directional field's grid, ``(L, 3)``:
    ``w = (u, v, -1) / |(u, v, -1)|`` for the grid's ``(u, v)`` (paper Sec. 7)."""
    uv = field.grid.positions().reshape(-1, 3)
    return coords_direction(uv[:, 0], uv[:, 1])


def _fit_directional(field: Field, model: str, centre, centre_depth) -> BaselineFit:
    """A directional field's fit: one set of directions (the capture's) for every pixel,
    unit irradiance (no distance to normalise). ``direction_mode`` is ``"capture"``."""
    has_centre = centre is not None or field.depth is not None or centre_depth is not None
    c_pt = object_centre(field, centre, centre_depth) if has_centre else np.full(3, np.nan)
    coef, chroma = _fit_pixels(field, model, capture_directions(field), None, c_pt)
    return BaselineFit(model, coef, chroma, "capture", c_pt)


def _fit_pixels(field: Field, model: str, lights: np.ndarray, points, c_pt):
    """Per-pixel least squares in chunks: ``(coef float32, chroma float32 | None)``;
    ``points`` None for a directional capture (``lights`` are directions)."""
    nr, nq, h, w, c = field.samples.shape
    flat = field.samples.reshape(nr * nq, h * w, c)
    k = TERMS[model]
    step = max(1, CHUNK_BYTES // (8 * len(lights) * (k + c + 3)))
    coef = np.empty((h * w, k, 1 if model == "ptm-lrgb" else c))
    chroma = np.empty((h * w, c)) if model == "ptm-lrgb" else None
    directional = field.light_kind == "directional"
    for s in range(0, h * w, step):
        sl = slice(s, min(s + step, h * w))
        origin = None if directional else c_pt if points is None else points.reshape(-1, 3)[sl]
        part, part_chroma = _fit_chunk(model, lights, origin, flat[:, sl])
        coef[sl] = part
        if chroma is not None:
            chroma[sl] = part_chroma
    coef = np.moveaxis(coef, 1, 2).reshape(h, w, -1, k)
    if model == "ptm-lrgb":
        coef = coef[:, :, 0]
        chroma = chroma.reshape(h, w, c).astype(np.float32)
    return coef.astype(np.float32), chroma
