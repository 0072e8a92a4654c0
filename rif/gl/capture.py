"""GL capture (``rif synth --backend gl``): a scene's field rendered on the GPU path.

The twin of :func:`rif.scenes.truth.synthesize`: the scene's G-buffer (:func:`rif.scenes.truth.surface`:
positions, frames, view directions, materials) is uploaded once as float32 textures,
and ``shaders/capture.frag`` evaluates the one exposure formula
(``shaders/include/exposure.glsl``) with the BRDFs in GLSL, one include per model of
:mod:`rif.theory.brdf` (``shaders/include/brdf_<model>.glsl``, the same formulas and guards).
A scene compiles only the models it uses.

Batches: one instanced draw renders many lights into one float32 framebuffer
(``shaders/capture.vert``: instance ``b`` is light ``b`` of the batch, a rectangle over
rows ``[b H, (b + 1) H)``), so that reading it back writes the samples' ``(B, H, W, C)``
memory directly; between draws only two integer uniforms change. The light positions
live in a texture, one row per batch.

Precision (float32 against the float64 truth; measured worst over random and
highlight-centred light grids, in units of ``I_max``):

- lobes: ``pow(x, k)`` in float32 with ``x`` near 1 loses about ``k`` roundings, more
  with GLSL's ``log2`` (promised only to 2^-21 absolute near 1): on ``stiff`` (k = 800)
  that is 1.2e-3 I_max, over the 1e-4 bound. The lobe bases are formed as ``1 - y``
  with ``y`` computed directly (chords) and ``log2(1 - y)`` by a series in ``y``
  (``shaders/include/brdf_powers.glsl``); what remains is the light direction's own
  rounding, amplified by at most ``sqrt(k / e)`` (the steepest slope of ``cos^k``):
  1.3e-5 I_max on ``stiff``, whose highlights reach 9 I_max; about 1e-6 on the others.
- positions: light and surface positions are split into float32 ``hi + lo`` parts of
  their float64 offset from a reference point (the centre of the surface's bounding
  box), and the shader forms ``(L_hi - P_hi) + (L_lo - P_lo)``, so the direction and
  ``1/d^2`` carry the rounding of ``d``, not of the coordinates (up to 5 on ``stiff``
  against ``d`` ~ 0.3): 1.8e-5 -> 1.3e-5 I_max there. The reference point on its own
  gains nothing measurable there (lights and surface spread over several units); it
  keeps the coordinates small for scenes far from the origin.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rif.theory.brdf import BlinnPhong, Lafortune, Lambert, OrenNayar, Ward
from rif.errors import InputError
from rif.core.field import Field, LightGrid
from rif.scenes.scene import GBuffer, Scene, gbuffer, load_scene
from rif.progress import progress_bar
from rif.scenes.truth import Surface, field_meta, surface, synthesize
from rif.gl.passes import GLPass
from rif.gl.programs import set_uniform, write_uniform

if TYPE_CHECKING:
    import moderngl

MODELS = ("lambert", "lafortune", "blinn", "ward", "oren-nayar")  # capture.frag's MODEL_* ids
VERTEX, FRAGMENT = "capture.vert", "capture.frag"
FRAMEBUFFER_BYTES = 64 * 2**20  # colour buffer of one batch (lights x H x W x 4 channels)
ACCURACY = 1e-4  # the bound on max |GL - truth| / I_max (checked by the tests)


def brdf_define(model: str) -> str:
    """The ``#define`` flag of a BRDF model: ``"oren-nayar"`` -> ``"BRDF_OREN_NAYAR"``."""
    return "BRDF_" + model.upper().replace("-", "_")


@dataclass(frozen=True)
class MaterialUniforms:
    """capture.frag's material uniforms for a scene.

    ``model`` int32 ``(M,)`` (index into :data:`MODELS`), ``param`` float32 ``(M, 4)``:
    lambert ``(rho, 0, 0, 0)``, lafortune ``(diffuse, first lobe, lobe count, 0)``, blinn
    ``(ks, n, diffuse, 0)``, ward ``(rho_d, rho_s, alpha_x, alpha_y)``, oren-nayar
    ``(rho, A, B, 0)``; ``color`` float32 ``(M, 3)`` (one channel: the mean, repeated);
    ``lobe`` float32 ``(L, 4)`` ``(Cx, Cy, Cz, k)`` and ``norm`` float32 ``(L, 4)``
    ``(1 - Cx^2/B, 1 - Cy^2/B, 1 - Cz^2/B, k/2 log2 B)``, ``B = max C^2``, the Lafortune
    lobes of every material (``L >= 1``, zero-padded).
    """

    model: np.ndarray
    param: np.ndarray
    color: np.ndarray
    lobe: np.ndarray
    norm: np.ndarray
    models: frozenset[str]


def _lobe_norm(cx: float, cy: float, cz: float, k: float) -> tuple[float, float, float, float]:
    """``(1 - Cx^2/B, 1 - Cy^2/B, 1 - Cz^2/B, k/2 log2 B)`` in float64 (see brdf_lafortune.glsl)."""
    c2 = np.array([cx, cy, cz]) ** 2
    b = float(c2.max())
    if b == 0.0:
        return 1.0, 1.0, 1.0, 0.0  # c = 0: the shader's guard turns the lobe off
    return (*(1.0 - c2 / b), 0.5 * k * math.log2(b))


def material_uniforms(scene: Scene) -> MaterialUniforms:
    """The material uniforms of ``scene`` (see :class:`MaterialUniforms`).

    Raises
    ------
    InputError : a material whose BRDF model has no GLSL include.
    """
    n = len(scene.materials)
    model = np.zeros(n, np.int32)
    param = np.zeros((n, 4), np.float64)
    color = np.zeros((n, 3), np.float64)
    lobes: list[tuple[float, ...]] = []
    norms: list[tuple[float, ...]] = []
    for m, material in enumerate(scene.materials):
        brdf = material.brdf
        color[m] = np.resize(material.factor(scene.channels), 3)
        if isinstance(brdf, Lambert):
            param[m, 0] = brdf.rho
        elif isinstance(brdf, Lafortune):
            param[m, :3] = brdf.diffuse, len(lobes), len(brdf.lobes)
            lobes += brdf.lobes
            norms += [_lobe_norm(*lobe) for lobe in brdf.lobes]
        elif isinstance(brdf, BlinnPhong):
            param[m, :3] = brdf.ks, brdf.n, brdf.diffuse
        elif isinstance(brdf, Ward):
            param[m] = brdf.rho_d, brdf.rho_s, brdf.alpha_x, brdf.alpha_y
        elif isinstance(brdf, OrenNayar):
            param[m, :3] = brdf.rho, *brdf.ab
        else:
            raise InputError(f"material {material.name!r}: BRDF {brdf.spec()!r} has no GLSL "
                             f"version (GL capture has {', '.join(MODELS)}); use --backend numpy")
        model[m] = MODELS.index(brdf.name)
    lobe = np.zeros((max(len(lobes), 1), 4), np.float32)
    norm = np.zeros_like(lobe)
    if lobes:
        lobe[:] = lobes
        norm[:] = norms
    used = frozenset(MODELS[i] for i in model)
    return MaterialUniforms(model, param.astype(np.float32), color.astype(np.float32), lobe,
                            norm, used)


def capture_defines(uniforms: MaterialUniforms) -> dict[str, int]:
    """capture.frag's specialisation: materials, the models used (1) or not (0), lobes."""
    defines = {"MATERIALS": len(uniforms.model)}
    defines.update({brdf_define(m): int(m in uniforms.models) for m in MODELS})
    if "lafortune" in uniforms.models:
        defines["LAFORTUNE_LOBES"] = len(uniforms.lobe)
    return defines


def split_float64(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a`` float64 as float32 ``hi + lo`` (``hi`` the rounding, ``lo`` the remainder)."""
    hi = a.astype(np.float32)
    return hi, (a - hi).astype(np.float32)


def _gl_limit(ctx: moderngl.Context) -> int:
    """The largest framebuffer side this context renders to."""
    info = ctx.info
    return int(min(info["GL_MAX_TEXTURE_SIZE"], info["GL_MAX_RENDERBUFFER_SIZE"],
                   *info["GL_MAX_VIEWPORT_DIMS"]))


class GLCapture(GLPass):
    """A scene's G-buffer uploaded to GL, ready to render samples under many lights.

    Parameters
    ----------
    scene : the scene (no shadows: the GL path is local reflection only).
    gbuf : its G-buffer (default: computed with :func:`rif.scenes.scene.gbuffer`).
    ctx : a context from :mod:`rif.gl.context`; None makes (and later releases) one.
    framebuffer_bytes : the colour buffer's budget; it sets the lights per draw.
    """

    def __init__(self, scene: Scene, gbuf: GBuffer | None = None, *,
                 ctx: moderngl.Context | None = None,
                 framebuffer_bytes: int = FRAMEBUFFER_BYTES) -> None:
        if scene.shadows:
            raise InputError(f"scene {scene.name!r} casts shadows, which GL capture does not "
                             "(local reflection only); use --backend numpy")
        self.scene = scene
        self.gbuf = gbuf if gbuf is not None else gbuffer(scene)
        self.uniforms = material_uniforms(scene)
        super().__init__(ctx)
        self.height, self.width = self.gbuf.shape
        self.channels = scene.channels
        self._textures: list = []  # (unit, uniform name, texture) of the G-buffer
        try:
            self._setup(framebuffer_bytes)
        except BaseException:
            self.release()
            raise

    def _setup(self, framebuffer_bytes: int) -> None:
        """Check the size, upload the G-buffer, build the program and the framebuffer."""
        ctx, h, w = self.ctx, self.height, self.width
        self._limit = limit = _gl_limit(ctx)
        if w > limit or h > limit:
            raise InputError(f"the scene's {w}x{h} pixels exceed this GL's largest "
                             f"framebuffer ({limit}); use --backend numpy")
        pixel_bytes = 16 if self.channels == 3 else 4
        self.lights_per_batch = max(1, min(limit // h, framebuffer_bytes // (pixel_bytes * w * h)))
        self._upload(surface(self.scene, self.gbuf))
        self.program, self._vao = self.program_for(VERTEX, FRAGMENT,
                                                   capture_defines(self.uniforms))
        self.target((w, self.lights_per_batch * h), 4 if self.channels == 3 else 1,
                    renderbuffer=True)

    # -- uploads ---------------------------------------------------------------------

    def _texture(self, unit: int, name: str, data: np.ndarray):
        """Upload float32 ``data`` ``(rows, cols, 4)`` as texture unit ``unit`` of ``name``."""
        rows, cols, comps = data.shape
        tex = self.texture((cols, rows), comps, np.ascontiguousarray(data).tobytes())
        tex.repeat_x = tex.repeat_y = False
        self._textures.append((unit, name, tex))
        return tex

    def _upload(self, surf: Surface) -> None:
        """The G-buffer as the four RGBA32F textures capture.frag reads (see its table)."""
        h, w = self.height, self.width
        if surf.count:
            lo, hi = surf.position.min(axis=0), surf.position.max(axis=0)
            self.reference = 0.5 * (lo + hi)
        else:
            self.reference = np.zeros(3)
        p_hi, p_lo = split_float64(surf.position - self.reference)
        v = surf.view_local
        packed = {
            "u_surface_hi": (p_hi, surf.material.astype(np.float64), -1.0),
            "u_surface_lo": (p_lo, v[:, 0], 0.0),
            "u_normal": (surf.normal, v[:, 1], 0.0),
            "u_tangent": (surf.tangent, v[:, 2], 0.0),
        }
        for name, (xyz, w_channel, fill) in packed.items():
            data = np.zeros((h * w, 4), np.float32)
            data[:, 3] = fill
            data[surf.pixel, :3] = xyz
            data[surf.pixel, 3] = w_channel
            self._texture(len(self._textures), name, data.reshape(h, w, 4))

    def _light_textures(self, positions: np.ndarray) -> list:
        """Light positions ``(N, 3)`` float64 as ``u_light_hi`` / ``u_light_lo``: light ``b`` of
        batch ``r`` at texel ``(b, r)``, RGBA32F (``w`` unused)."""
        n, per = len(positions), self.lights_per_batch
        rows = -(-n // per)
        padded = np.zeros((rows * per, 4))
        padded[:n, :3] = positions - self.reference
        out = []
        for part in split_float64(padded):
            tex = self.ctx.texture((per, rows), 4, part.tobytes(), dtype="f4")
            tex.filter = (self.ctx.NEAREST, self.ctx.NEAREST)
            out.append(tex)
        return out

    def _set_uniforms(self, lights: list) -> None:
        prog, u = self.program, self.uniforms
        units = [(unit, name, tex) for unit, name, tex in self._textures]
        units += [(len(units) + k, name, tex)
                  for k, (name, tex) in enumerate(zip(("u_light_hi", "u_light_lo"), lights,
                                                      strict=True))]
        for unit, name, tex in units:
            tex.use(unit)
            set_uniform(prog, name, unit)
        set_uniform(prog, "u_height", self.height)
        for name, values in (("u_material_model", u.model), ("u_material_param", u.param),
                             ("u_material_color", u.color), ("u_lafortune_lobe", u.lobe),
                             ("u_lafortune_norm", u.norm)):
            size = prog[name].array_length if name in prog else 0
            write_uniform(prog, name, np.ascontiguousarray(values[:size]).tobytes())

    # -- rendering -------------------------------------------------------------------

    def render(self, positions: np.ndarray, out: np.ndarray | None = None,
               progress: bool = False) -> np.ndarray:
        """Samples under unit point lights at ``positions`` float64 ``(N, 3)``.

        Returns ``out`` (or a new array): float32 ``(N, H, W, C)``, C-contiguous; 0 where
        no surface reflects towards the camera, as ``rif.scenes.truth.synthesize`` gives.
        """
        positions = np.asarray(positions, np.float64).reshape(-1, 3)
        n, h, w, c = len(positions), self.height, self.width, self.channels
        if out is None:
            out = np.empty((n, h, w, c), np.float32)
        if out.shape != (n, h, w, c) or out.dtype != np.float32 or not out.flags.c_contiguous:
            raise ValueError(f"out must be C-contiguous float32 {(n, h, w, c)}, not "
                             f"{out.dtype} {out.shape}")
        if n == 0:
            return out
        bar = progress_bar(n, "synthesising (gl)", progress)
        chunk = self.lights_per_batch * self._limit  # lights one light texture holds
        try:
            with self.scope():
                for first in range(0, n, chunk):
                    self._render_chunk(positions[first:first + chunk], out[first:first + chunk],
                                       bar)
        finally:
            if bar is not None:
                bar.close()
        return out

    def _render_chunk(self, positions: np.ndarray, out: np.ndarray, bar) -> None:
        """Draw and read back ``positions`` (at most one light texture's worth) into ``out``."""
        n, h, w, per = len(positions), self.height, self.width, self.lights_per_batch
        lights = self._light_textures(positions)
        try:
            self._set_uniforms(lights)
            for start in range(0, n, per):
                count = min(per, n - start)
                set_uniform(self.program, "u_batch", start // per)
                set_uniform(self.program, "u_batch_lights", count)
                viewport = (0, 0, w, count * h)
                self.draw(self._vao, viewport, self.ctx.TRIANGLE_STRIP, vertices=4,
                          instances=count, replace=True)  # each batch is read back alone
                self.fbo.read_into(out[start:start + count], viewport=viewport,
                                   components=self.channels, dtype="f4")
                if bar is not None:
                    bar.update(count)
        finally:
            for tex in lights:
                tex.release()


def synthesize_gl(scene: Scene, *, grid: LightGrid | None = None, gbuf: GBuffer | None = None,
                  progress: bool = False, ctx: moderngl.Context | None = None) -> Field:
    """Render every sample of the light grid (the scene's, or ``grid``) on the GPU path.

    The same Field as :func:`rif.scenes.truth.synthesize` (float precision): samples float32
    ``(nr, nq, H, W, C)``, ``depth`` the G-buffer depth as float32 (``inf`` where nothing
    is seen), ``mask`` its coverage; computed in float32 with the BRDFs in GLSL.

    Raises
    ------
    InputError : a scene with shadows, a BRDF without a GLSL version, or an image larger
        than the context's framebuffers.
    GLUnavailable : ``ctx`` is None and no OpenGL 3.3 context can be made.
    """
    grid = grid or scene.grid
    gbuf = gbuf if gbuf is not None else gbuffer(scene)
    h, w, c = scene.camera.height, scene.camera.width, scene.channels
    samples = np.empty((grid.nr, grid.nq, h, w, c), np.float32)
    with GLCapture(scene, gbuf, ctx=ctx) as cap:
        cap.render(grid.positions().reshape(-1, 3), out=samples.reshape(grid.count, h, w, c),
                   progress=progress)
        renderer = cap.ctx.info["GL_RENDERER"]
    meta = dict(field_meta(scene, gbuf, "float", "rif.gl.capture.synthesize_gl"),
                gl_renderer=renderer)
    return Field(samples, grid, scene.camera, scene.i_max, depth=gbuf.depth.astype(np.float32),
                 mask=gbuf.coverage.copy(), meta=meta)


def _spread_grid(grid: LightGrid, lights: int) -> LightGrid:
    """About ``lights`` lights (at least 2x2) spread evenly over ``grid``'s ranges."""
    nq = max(2, round(math.sqrt(lights)))
    nr = max(2, -(-lights // nq))
    (q0, q1), (r0, r1) = grid.q_range, grid.r_range
    return LightGrid(q0, (q1 - q0) / (nq - 1), nq, r0, (r1 - r0) / (nr - 1), nr)


def capture_benchmark(scene_name: str = "glossy-blob", lights: int = 64, *,
                      resolution: tuple[int, int] | None = None, repeats: int = 3,
                      ctx: moderngl.Context | None = None) -> dict:
    """GL capture against the NumPy truth on the same work, measured in the same run.

    ``lights`` light positions spread over the scene's grid (rounded to a grid of at least
    2x2), at the scene's resolution unless ``resolution = (W, H)``. The G-buffer is made
    once and shared; GL time is the best of ``repeats`` whole ``synthesize_gl`` runs after
    a warm-up (compile, upload, draw and readback included), NumPy time one ``synthesize``.

    Returns a dict: ``scene``, ``width``, ``height``, ``channels``, ``lights``,
    ``renderer``, ``gl_seconds``, ``numpy_seconds``, ``gl_samples_per_second`` and
    ``numpy_samples_per_second`` (light images per second), ``speedup``,
    ``max_error_over_i_max`` (max |GL - truth| / I_max) and ``accuracy_bound`` (1e-4).
    """
    scene = load_scene(scene_name)
    if resolution is not None:
        scene = scene.with_resolution(*resolution)
    grid = _spread_grid(scene.grid, lights)
    gbuf = gbuffer(scene)
    own = ctx is None
    if own:
        from rif.gl.context import create_context

        ctx = create_context()
    try:
        warm = LightGrid(grid.q0, grid.dq, 2, grid.r0, grid.dr, 2)
        synthesize_gl(scene, grid=warm, gbuf=gbuf, ctx=ctx)
        gl_times = []
        for _ in range(max(1, repeats)):
            start = time.perf_counter()
            field = synthesize_gl(scene, grid=grid, gbuf=gbuf, ctx=ctx)
            gl_times.append(time.perf_counter() - start)
        renderer = ctx.info["GL_RENDERER"]
    finally:
        if own:
            ctx.release()
    start = time.perf_counter()
    truth = synthesize(scene, grid=grid, gbuf=gbuf, progress=False)
    np_seconds = time.perf_counter() - start
    gl_seconds = min(gl_times)
    err = float(np.max(np.abs(field.samples.astype(np.float64) - truth.samples)))
    return {
        "scene": scene.name, "width": scene.camera.width, "height": scene.camera.height,
        "channels": scene.channels, "lights": grid.count, "renderer": renderer,
        "gl_seconds": gl_seconds, "numpy_seconds": np_seconds,
        "gl_samples_per_second": grid.count / gl_seconds,
        "numpy_samples_per_second": grid.count / np_seconds,
        "speedup": np_seconds / gl_seconds,
        "max_error_over_i_max": err / scene.i_max, "accuracy_bound": ACCURACY,
    }


__all__ = ["ACCURACY", "MODELS", "GLCapture", "MaterialUniforms", "brdf_define",
           "capture_benchmark", "capture_defines", "material_uniforms", "split_float64",
           "synthesize_gl"]
