"""The reflected irradiance field: light grid, camera, samples, optional depth.

Conventions (docs/design.md §1): the qr plane is ``z = 0``, ``q`` is world ``x``, ``r`` is
world ``y`` (down in the image), the scene lies at ``z > 0``. Sample ``[j, i]`` is
the image under a unit-intensity point light at ``(q0 + i*dq, r0 + j*dr, 0)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from rif.errors import InputError


LIGHT_KINDS = ("point", "directional")  # what a field's grid samples
MAX_AXIS_SAMPLES = 9999  # a field file names its samples with four digits per axis
MAX_GRID_STEPS = 1e9  # a grid description (a plan, a bound) may be finer than any field file


class FieldError(InputError):
    """A field, grid or camera that is not valid; the message says what and why."""


@dataclass(frozen=True)
class LightGrid:
    """A regular grid of light positions on the qr plane.

    ``q_i = q0 + i*dq`` for ``i in [0, nq)``, ``r_j = r0 + j*dr`` for ``j in [0, nr)``.
    """

    q0: float
    dq: float
    nq: int
    r0: float
    dr: float
    nr: int

    def __post_init__(self) -> None:
        for name in ("q0", "dq", "r0", "dr"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise FieldError(f"grid.{name} must be finite, not {value}")
        for name in ("dq", "dr"):
            if getattr(self, name) <= 0:
                raise FieldError(f"grid.{name} must be > 0, not {getattr(self, name)}")
        for name in ("nq", "nr"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < 2:
                raise FieldError(
                    f"grid.{name} must be an integer >= 2 (bilinear interpolation needs two "
                    f"samples per axis), not {getattr(self, name)}"
                )

    @classmethod
    def covering(
        cls, q_range: tuple[float, float], r_range: tuple[float, float], spacing: float
    ) -> LightGrid:
        """The grid of spacing at most ``spacing`` whose samples span both ranges exactly."""
        if not spacing > 0:
            raise FieldError(f"grid spacing must be > 0, not {spacing}")
        (qa, qb), (ra, rb) = q_range, r_range
        steps = max((qb - qa) / spacing, (rb - ra) / spacing)  # a float: inf for a tiny spacing
        if not steps < MAX_GRID_STEPS:
            raise FieldError(f"grid spacing {spacing:g} over q {qa:g}..{qb:g}, r {ra:g}..{rb:g} needs "
                             f"{steps:.3g} samples per axis; at most {MAX_GRID_STEPS:g}")
        nq = max(2, math.ceil((qb - qa) / spacing - 1e-9) + 1)
        nr = max(2, math.ceil((rb - ra) / spacing - 1e-9) + 1)
        return cls(qa, (qb - qa) / (nq - 1), nq, ra, (rb - ra) / (nr - 1), nr)

    @property
    def q(self) -> np.ndarray:
        """Sample q coordinates, float64 shape ``(nq,)``."""
        return self.q0 + self.dq * np.arange(self.nq)

    @property
    def r(self) -> np.ndarray:
        """Sample r coordinates, float64 shape ``(nr,)``."""
        return self.r0 + self.dr * np.arange(self.nr)

    @property
    def q_range(self) -> tuple[float, float]:
        return (self.q0, self.q0 + self.dq * (self.nq - 1))

    @property
    def r_range(self) -> tuple[float, float]:
        return (self.r0, self.r0 + self.dr * (self.nr - 1))

    @property
    def count(self) -> int:
        return self.nq * self.nr

    def positions(self) -> np.ndarray:
        """World positions of every sample light, float64 shape ``(nr, nq, 3)``."""
        qq, rr = np.meshgrid(self.q, self.r)
        return np.stack([qq, rr, np.zeros_like(qq)], axis=-1)

    def index(self, q: float | np.ndarray, r: float | np.ndarray) -> tuple:
        """Continuous grid coordinates ``(fi, fj)`` of a qr point (0 at the first sample)."""
        return (np.asarray(q) - self.q0) / self.dq, (np.asarray(r) - self.r0) / self.dr


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera with OpenCV intrinsics and a camera-to-world pose.

    ``K`` float64 ``(3, 3)``; ``R`` float64 ``(3, 3)`` camera-to-world rotation;
    ``C`` float64 ``(3,)`` centre; the image is ``width`` x ``height`` pixels.
    """

    K: np.ndarray
    R: np.ndarray
    C: np.ndarray
    width: int
    height: int

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        R = np.asarray(self.R, dtype=np.float64)
        C = np.asarray(self.C, dtype=np.float64)
        if K.shape != (3, 3) or R.shape != (3, 3) or C.shape != (3,):
            raise FieldError(
                f"camera K and R must be 3x3 and C a 3-vector, not {K.shape}, {R.shape}, {C.shape}"
            )
        if not (np.all(np.isfinite(K)) and np.all(np.isfinite(R)) and np.all(np.isfinite(C))):
            raise FieldError("camera K, R and C must be finite")
        if K[0, 0] <= 0 or K[1, 1] <= 0 or K[2, 2] != 1 or K[1, 0] or K[2, 0] or K[2, 1]:
            raise FieldError(f"camera K must be [[fx,s,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0, not {K.tolist()}")
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise FieldError("camera R must be a rotation (orthonormal, det +1)")
        if int(self.width) < 1 or int(self.height) < 1:
            raise FieldError(f"camera resolution must be positive, not {self.width}x{self.height}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @classmethod
    def looking_down_z(
        cls, width: int, height: int, fov_deg: float, z0: float, center: tuple = (0.0, 0.0)
    ) -> Camera:
        """The default camera: centre ``(x, y, z0)``, ``R = I``, looking along ``+z``.

        ``fov_deg`` is the horizontal field of view; pixels are square.
        """
        f = 0.5 * width / math.tan(math.radians(fov_deg) / 2)
        K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])
        return cls(K, np.eye(3), np.array([center[0], center[1], z0], float), width, height)

    def with_resolution(self, width: int, height: int) -> Camera:
        """The same camera resampled to another resolution (same field of view)."""
        sx, sy = width / self.width, height / self.height
        K = self.K.copy()
        K[0, 0] *= sx
        K[0, 1] *= sx
        K[1, 1] *= sy
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        return replace(self, K=K, width=width, height=height)

    def rays(self) -> np.ndarray:
        """Unit world ray directions of every pixel centre, float64 ``(H, W, 3)``."""
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height))
        pix = np.stack([u, v, np.ones_like(u)], axis=-1)
        d = pix @ np.linalg.inv(self.K).T @ self.R.T
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates ``(u, v)`` of world points ``(..., 3)``; ``(..., 2)``."""
        cam = (np.asarray(points, float) - self.C) @ self.R
        pix = cam @ self.K.T
        return pix[..., :2] / pix[..., 2:3]


CHANNELS_BY_COUNT = {1: ("Y",), 3: ("R", "G", "B")}


def coverage_mask(mask: np.ndarray) -> np.ndarray:
    """A coverage mask as bool ``(H, W)``: bool as it is; numbers must be all 0/1 or all
    0/255 (an 8-bit mask image), non-zero meaning covered; anything else is refused."""
    m = np.asarray(mask)
    if m.dtype == bool:
        return m
    if m.dtype.kind not in "uif":
        raise FieldError(f"field mask must be bool or numbers, not {m.dtype}")
    values = set(np.unique(m).tolist()) if m.size else set()
    if not (values <= {0, 1} or values <= {0, 255}):
        shown = sorted(values - {0, 1, 255})[:3] or sorted(values)[:3]
        raise FieldError(f"field mask must hold 0/1 (or 0/255 from an 8-bit image), not {shown}")
    return m != 0


@dataclass(frozen=True, eq=False)
class Field:
    """A reflected irradiance field.

    Attributes
    ----------
    samples : float32 ``(nr, nq, H, W, C)``, linear exposure, ``C`` in {1, 3}.
    grid : the light grid; ``samples[j, i]`` is lit from ``(grid.q[i], grid.r[j], 0)``.
    camera : the fixed camera.
    i_max : exposure of greylevel 255 (docs/design.md §1).
    depth : float32 ``(H, W)`` distance along each viewing ray, or None; ``inf`` where
        nothing is seen.
    mask : bool ``(H, W)`` coverage (a surface is seen), or None (all covered).
    light_kind : ``"point"`` (the grid is light positions on the qr plane, unit
        intensity) or ``"directional"`` (the grid is over the plane at infinity,
        ``(u, v) = (w_x / -w_z, w_y / -w_z)`` for the unit direction ``w`` towards the
        light, unit irradiance; paper Sec. 7).
    """

    samples: np.ndarray
    grid: LightGrid
    camera: Camera
    i_max: float
    depth: np.ndarray | None = None
    mask: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    light_kind: str = "point"

    def __post_init__(self) -> None:
        if self.light_kind not in LIGHT_KINDS:
            raise FieldError(f"field light_kind must be one of {LIGHT_KINDS}, not {self.light_kind!r}")
        s = self.samples
        if s.ndim != 5:
            raise FieldError(f"field samples must have shape (nr, nq, H, W, C), not {s.shape}")
        nr, nq, h, w, c = s.shape
        if (nr, nq) != (self.grid.nr, self.grid.nq):
            raise FieldError(
                f"field samples hold a {nq}x{nr} light grid but the grid says "
                f"{self.grid.nq}x{self.grid.nr}"
            )
        if (w, h) != (self.camera.width, self.camera.height):
            raise FieldError(
                f"field samples are {w}x{h} pixels but the camera is "
                f"{self.camera.width}x{self.camera.height}"
            )
        if c not in CHANNELS_BY_COUNT:
            raise FieldError(f"field samples must have 1 or 3 channels, not {c}")
        if not np.isfinite(s).all():  # one pass; NaN would leak into every relit pixel it touches
            bad = int(np.count_nonzero(~np.isfinite(s)))
            raise FieldError(f"field samples hold {bad} NaN/Inf values; replace them before relighting")
        if not (math.isfinite(self.i_max) and self.i_max > 0):
            raise FieldError(f"field i_max must be finite and > 0, not {self.i_max}")
        for name in ("depth", "mask"):
            a = getattr(self, name)
            if a is not None and np.shape(a) != (h, w):
                raise FieldError(f"field {name} must have shape {(h, w)}, not {np.shape(a)}")
        if self.mask is not None:
            object.__setattr__(self, "mask", coverage_mask(self.mask))
        if self.depth is not None and np.asarray(self.depth).dtype.kind != "f":
            raise FieldError(f"field depth must be floating point, not {np.asarray(self.depth).dtype}")

    @property
    def shape(self) -> tuple[int, int, int]:
        """Image shape ``(H, W, C)``."""
        return self.samples.shape[2:]

    @property
    def channels(self) -> tuple[str, ...]:
        return CHANNELS_BY_COUNT[self.samples.shape[-1]]

    @property
    def nbytes(self) -> int:
        return int(self.samples.nbytes)

    def sample(self, i: int, j: int) -> np.ndarray:
        """The image under light ``(q_i, r_j)``, float32 ``(H, W, C)``."""
        return self.samples[j, i]
