"""Scenes: exact G-buffers for every shape, the shipped presets, TOML errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rif.theory.brdf import Lambert
from rif.core.field import Camera, LightGrid
from rif.scenes.implicit import ArrayRelief, Blob, HeightField, ProceduralRelief
from rif.scenes.scene import Material, Scene, SceneError, gbuffer, list_presets, load_scene
from rif.scenes.shapes import Mesh, Plane, Sphere, read_obj

from tests.helpers import fresh_rng

ON_SURFACE = 1e-12  # |hit - surface| for closed-form shapes: a Newton-polished double
HF_SURFACE = 1e-9  # |z - h(x, y)| at height-field hits (t bisected to 1e-12, slopes < 10)
UNIT = 1e-12  # |norm - 1| of normalised double vectors
PRESETS = ("coin", "glossy-blob", "glossy-blob-diffuse", "lambert-sphere", "steel-plate", "stiff")


def _scene(objects, width=64, height=48, z0=-1.0, fov=45.0, materials=1) -> Scene:
    cam = Camera.looking_down_z(width, height, fov, z0)
    mats = tuple(Material(f"m{i}", Lambert(0.3), np.ones(3)) for i in range(materials))
    return Scene("test", cam, LightGrid(-1.0, 0.5, 5, -1.0, 0.5, 5), 1.0, 1, tuple(objects), mats)


def _rays(scene: Scene) -> np.ndarray:
    return scene.camera.rays()


# --------------------------------------------------------------------------- closed-form shapes
def test_sphere_hits_lie_on_the_sphere_with_radial_normals():
    rng = fresh_rng("sphere")
    c = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(2.5, 4.0)])
    r = rng.uniform(0.5, 1.2)
    sc = _scene([Sphere(c, r, 0)])
    g = gbuffer(sc)
    p = g.position[g.coverage]
    assert g.coverage.sum() > 200
    np.testing.assert_array_less(np.abs(np.linalg.norm(p - c, axis=1) - r), ON_SURFACE * (1 + r))
    np.testing.assert_allclose(g.normal[g.coverage], (p - c) / r, rtol=0, atol=1e-12)
    # Coverage is exact: the ray's distance to the centre decides (away from the silhouette).
    d = _rays(sc)
    oc = c - sc.camera.C
    miss = np.linalg.norm(np.cross(d, oc), axis=-1)  # distance of each ray's line to the centre
    clear = np.abs(miss - r) > 1e-9
    assert np.array_equal(g.coverage[clear], (miss < r)[clear])
    # Depth is the distance from C along the unit ray: the nearer root of the quadratic.
    b = d @ oc
    t_ref = b - np.sqrt(np.maximum(r * r - miss**2, 0))
    np.testing.assert_allclose(g.depth[g.coverage], t_ref[g.coverage], rtol=1e-11, atol=0)
    assert np.all(np.isinf(g.depth[~g.coverage])) and np.all(g.material[~g.coverage] == -1)


def test_plane_depth_is_analytic_and_rectangles_and_discs_clip():
    rng = fresh_rng("plane")
    zp = rng.uniform(1.5, 4.0)
    z0 = rng.uniform(-2.0, 0.0)
    sc = _scene([Plane([0.0, 0.0, zp], [0, 0, -1], 0)], z0=z0)
    g = gbuffer(sc)
    d = _rays(sc)
    assert g.coverage.all()
    np.testing.assert_allclose(g.depth, (zp - z0) / d[..., 2], rtol=1e-14, atol=0)
    np.testing.assert_allclose(g.position[..., 2], zp, rtol=0, atol=ON_SURFACE * zp)
    # A tilted rectangle: hits on the plane and inside the rectangle; coverage matches.
    n = np.array([rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), -1.0])
    n /= np.linalg.norm(n)
    c = np.array([0.1, -0.1, zp])
    rect = Plane(c, n, 0, size=(1.2, 0.7), tangent=[1, 0.3, 0])
    u, v = rect.axes
    g = gbuffer(_scene([rect], z0=z0))
    rel = g.position[g.coverage] - c
    np.testing.assert_array_less(np.abs(rel @ n), ON_SURFACE * 10)
    assert np.all(np.abs(rel @ u) <= 0.6 + 1e-12) and np.all(np.abs(rel @ v) <= 0.35 + 1e-12)
    # Every pixel whose analytic hit falls inside the rectangle is covered.
    t = ((c - sc.camera.C) @ n) / (d @ n)
    hit = sc.camera.C + t[..., None] * d - c
    inside = (np.abs(hit @ u) < 0.6 - 1e-9) & (np.abs(hit @ v) < 0.35 - 1e-9)
    assert np.array_equal(g.coverage | ~inside, np.ones_like(inside)) and inside.sum() > 100
    disc = gbuffer(_scene([Plane(c, n, 0, radius=0.5)], z0=z0))
    rel = disc.position[disc.coverage] - c
    assert disc.coverage.sum() > 50 and np.all(np.linalg.norm(rel, axis=1) <= 0.5 + 1e-12)


def test_nearest_hit_wins_across_objects():
    front = Sphere([0.0, 0.0, 2.5], 0.4, 1)
    back = Plane([0.0, 0.0, 3.0], [0, 0, -1], 0)
    sc = _scene([back, front], materials=2)
    g = gbuffer(sc)
    on_sphere = g.material == 1
    assert on_sphere.sum() > 20 and (g.material == 0).sum() > 20 and g.coverage.all()
    plane_depth = (3.0 - sc.camera.C[2]) / _rays(sc)[..., 2]
    assert np.all(g.depth[on_sphere] < plane_depth[on_sphere])
    # Exactly the pixels whose ray meets the sphere show it.
    d, oc = _rays(sc), front.center - sc.camera.C
    miss = np.linalg.norm(np.cross(d, oc), axis=-1)
    clear = np.abs(miss - 0.4) > 1e-9
    assert np.array_equal(on_sphere[clear], (miss < 0.4)[clear])
    np.testing.assert_allclose(g.position[g.material == 0][:, 2], 3.0, atol=1e-12)


# --------------------------------------------------------------------------- height fields
def _relief(rng) -> ProceduralRelief:
    return ProceduralRelief((
        {"type": "gauss", "center": [rng.uniform(-0.3, 0.3), 0.1], "sigma": 0.25, "amp": 1.0},
        {"type": "ring", "center": [0.0, 0.0], "radius": 0.7, "width": 0.06, "amp": 0.8},
        {"type": "waves", "k": [rng.uniform(5, 15), 4.0], "amp": 0.1, "phase": 0.3},
    ))


def _assert_first_hit(shape_f, o, d, t, samples=400):
    """Along each ray from the camera, f keeps the sign it had at t = 0 until the hit."""
    ts = np.linspace(0, 1, samples)[None, :] * t[:, None] * (1 - 1e-9)
    vals = shape_f(o + ts[..., None] * d[:, None, :])
    assert np.all(vals < 0), f"{int(np.sum(np.any(vals >= 0, axis=1)))} rays cross before their hit"


def test_procedural_height_field_hits_are_on_the_surface_and_first():
    rng = fresh_rng("heightfield")
    scale = -rng.uniform(0.1, 0.3)
    hf = HeightField(_relief(rng), 3.0, 0, center=(0.05, -0.05), radius=1.1, scale=scale)
    sc = _scene([hf], width=80, height=60)
    g = gbuffer(sc)
    p = g.position[g.coverage]
    z, zx, zy = hf.surface(p[:, 0], p[:, 1])
    assert g.coverage.sum() > 1000
    np.testing.assert_array_less(np.abs(p[:, 2] - z), HF_SURFACE)
    assert np.all(np.hypot(p[:, 0] - 0.05, p[:, 1] + 0.05) <= 1.1 + 1e-9)
    # Analytic gradient against central differences (h = 1e-6: error ~ h^2 * h''' ~ 1e-10).
    e = 1e-6
    fdx = (hf.surface(p[:, 0] + e, p[:, 1])[0] - hf.surface(p[:, 0] - e, p[:, 1])[0]) / (2 * e)
    fdy = (hf.surface(p[:, 0], p[:, 1] + e)[0] - hf.surface(p[:, 0], p[:, 1] - e)[0]) / (2 * e)
    np.testing.assert_allclose(zx, fdx, atol=1e-7)
    np.testing.assert_allclose(zy, fdy, atol=1e-7)
    nn = np.stack([zx, zy, -np.ones_like(zx)], axis=1)
    np.testing.assert_allclose(g.normal[g.coverage], nn / np.linalg.norm(nn, axis=1)[:, None],
                               atol=1e-12)
    d = _rays(sc)[g.coverage]
    sel = rng.choice(len(p), 300, replace=False)
    _assert_first_hit(lambda q: q[..., 2] - hf.surface(q[..., 0], q[..., 1])[0],
                      sc.camera.C, d[sel], g.depth[g.coverage][sel])


def test_array_height_field_interpolates_its_samples_and_hits_exactly():
    rng = fresh_rng("heightmap")
    data = rng.random((9, 13))
    relief = ArrayRelief(data, (2.4, 1.6))
    ys, xs = np.meshgrid(np.linspace(-0.8, 0.8, 9), np.linspace(-1.2, 1.2, 13), indexing="ij")
    np.testing.assert_allclose(relief.eval(xs, ys)[0], data, atol=1e-14)  # through the samples
    lo, hi = relief.bounds()
    x = rng.uniform(-1.2 + 1e-3, 1.2 - 1e-3, 20000)  # inside: the map is clamped beyond its edge
    y = rng.uniform(-0.8 + 1e-3, 0.8 - 1e-3, 20000)
    h, hx, _ = relief.eval(x, y)
    assert lo <= h.min() and h.max() <= hi
    e = 1e-6
    # A central difference errs by at most M e / 2 where |h''| <= M (Taylor with the
    # curvature bound: the bicubic's h'' may jump at a knot inside [x - e, x + e]), plus
    # rounding, about 2 ulp(1) / (2 e).
    fd_tol = relief.curvature_bound() * e / 2 + 2 * np.finfo(float).eps / (2 * e)
    np.testing.assert_allclose(hx, (relief.eval(x + e, y)[0] - relief.eval(x - e, y)[0]) / (2 * e),
                               atol=fd_tol)
    # Second differences along random directions never exceed the curvature bound.
    u = rng.normal(size=(len(x), 2))
    u /= np.linalg.norm(u, axis=1)[:, None]
    s = 1e-4
    second = (relief.eval(x + s * u[:, 0], y + s * u[:, 1])[0] - 2 * h
              + relief.eval(x - s * u[:, 0], y - s * u[:, 1])[0]) / s**2
    assert np.abs(second).max() <= relief.curvature_bound()
    hf = HeightField(relief, 2.5, 0, center=(0.0, 0.0), size=(2.4, 1.6), scale=-0.3)
    sc = _scene([hf], width=72, height=54, fov=60)
    g = gbuffer(sc)
    p = g.position[g.coverage]
    assert g.coverage.sum() > 1000
    np.testing.assert_array_less(np.abs(p[:, 2] - hf.surface(p[:, 0], p[:, 1])[0]), HF_SURFACE)
    _assert_first_hit(lambda q: q[..., 2] - hf.surface(q[..., 0], q[..., 1])[0],
                      sc.camera.C, _rays(sc)[g.coverage][:400], g.depth[g.coverage][:400])


def test_height_field_second_material_follows_the_relief_level():
    relief = ProceduralRelief(({"type": "gauss", "center": [0, 0], "sigma": 0.4, "amp": 1.0},))
    hf = HeightField(relief, 3.0, 0, size=(2, 2), scale=-0.1, material2=1, level2=0.5)
    g = gbuffer(_scene([hf], materials=2))
    p = g.position[g.coverage]
    h = relief.eval(p[:, 0], p[:, 1])[0]
    assert np.array_equal(g.material[g.coverage] == 1, h >= 0.5) and (h >= 0.5).sum() > 20


# --------------------------------------------------------------------------- meshes
CUBE_OBJ = """# unit cube as quads (fan-triangulated), negative indices on one face
v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf -4 -8 -5 -1
"""


def test_obj_cube_matches_the_analytic_box(tmp_path: Path):
    path = tmp_path / "cube.obj"
    path.write_text(CUBE_OBJ)
    v, f, n, _ = read_obj(path)
    assert f.shape == (12, 3) and n is None
    rng = fresh_rng("cube")
    lo = np.array([rng.uniform(-0.6, -0.2), rng.uniform(-0.6, -0.2), rng.uniform(2.0, 3.0)])
    size = rng.uniform(0.5, 0.9, 3)
    mesh = Mesh(v * size + lo, f, 0)
    sc = _scene([mesh], width=80, height=60)
    g = gbuffer(sc)
    d = _rays(sc)
    with np.errstate(divide="ignore"):
        ta, tb = (lo - sc.camera.C) / d, (lo + size - sc.camera.C) / d
    t0, t1 = np.minimum(ta, tb).max(-1), np.maximum(ta, tb).min(-1)
    inside = t0 < t1 - 1e-9
    clear = np.abs(t0 - t1) > 1e-9
    assert inside.sum() > 100  # the box covers a real part of the image (not a vacuous test)
    assert np.array_equal(g.coverage[clear], inside[clear])
    both = g.coverage & inside
    np.testing.assert_allclose(g.depth[both], t0[both], rtol=1e-13)
    # Flat normals: the outward axis of the face that was hit (the slab that set t0).
    face = np.argmax(np.minimum(ta, tb), axis=-1)
    expect = np.zeros(d.shape)
    idx = np.nonzero(both)
    expect[(*idx, face[both])] = -np.sign(d[both][np.arange(both.sum()), face[both]])
    np.testing.assert_allclose(g.normal[both], expect[both], atol=1e-12)


def test_obj_smooth_normals_interpolate_vertex_normals(tmp_path: Path):
    path = tmp_path / "tri.obj"
    path.write_text("v -1 -1 3\nv 1 -1 3\nv 0 1 3\nvn 0 0 -1\nvn 0.6 0 -0.8\nvn 0 0.6 -0.8\n"
                    "f 1//1 3//3 2//2\n")
    v, f, n, nf = read_obj(path)
    g = gbuffer(_scene([Mesh(v, f, 0, n, nf)], fov=60))
    p = g.position[g.coverage]
    assert g.coverage.sum() > 100
    # Barycentric weights of the hit points, solved directly in the triangle's plane z = 3.
    a = np.array([[v[1, 0] - v[0, 0], v[2, 0] - v[0, 0]], [v[1, 1] - v[0, 1], v[2, 1] - v[0, 1]]])
    b1, b2 = np.linalg.solve(a, (p[:, :2] - v[0, :2]).T)
    nv = n / np.linalg.norm(n, axis=1)[:, None]
    ref = (1 - b1 - b2)[:, None] * nv[0] + b1[:, None] * nv[1] + b2[:, None] * nv[2]
    ref /= np.linalg.norm(ref, axis=1)[:, None]
    np.testing.assert_allclose(g.normal[g.coverage], ref, atol=1e-12)
    np.testing.assert_allclose(p[:, 2], 3.0, atol=1e-12)


# --------------------------------------------------------------------------- presets
@pytest.mark.parametrize("name", PRESETS)
def test_every_preset_loads_and_casts(name: str):
    assert name in list_presets()
    sc = load_scene(name)
    assert sc.name == name and sc.i_max > 0 and sc.channels in (1, 3)
    small = sc.with_resolution(48, 36)
    assert (small.camera.width, small.camera.height) == (48, 36)
    g = gbuffer(small)
    cov = g.coverage
    assert cov.sum() > 50, "the camera must see the object"
    assert np.all(g.material[cov] >= 0) and np.all(g.material[cov] < len(sc.materials))
    for a in (g.normal, g.tangent, g.view):
        np.testing.assert_allclose(np.linalg.norm(a[cov], axis=1), 1.0, atol=UNIT)
    np.testing.assert_allclose(np.sum(g.normal[cov] * g.tangent[cov], axis=1), 0.0, atol=1e-12)
    assert np.all(g.position[cov][:, 2] > 0), "the scene lies at z > 0"
    assert sc.camera.C[2] <= 0
    # First hits from outside see the outward side: N·V >= 0 (rounding aside).
    assert np.sum(g.normal[cov] * g.view[cov], axis=1).min() > -1e-9


def test_glossy_blob_nearest_point_is_exactly_z_min():
    sc = load_scene("glossy-blob")
    (blob,) = sc.objects
    assert isinstance(blob, Blob)
    p = blob.nearest_point()
    assert abs(p[2] - 1.803) < 1e-9
    assert abs(blob.value(p)) < 1e-12  # on the surface
    grad = blob.gradient(p)
    assert np.hypot(grad[0], grad[1]) < 1e-9 * np.linalg.norm(grad)  # normal is -z there
    # No surface point below it: dense vertical rays around the nearest point.
    xs, ys = np.meshgrid(np.linspace(p[0] - 0.3, p[0] + 0.3, 61),
                         np.linspace(p[1] - 0.3, p[1] + 0.3, 61))
    o = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    t = blob.intersect(o, np.tile([0.0, 0.0, 1.0], (len(o), 1)))[0]
    assert np.isfinite(t).sum() > 1000 and t[np.isfinite(t)].min() >= 1.803 - 1e-12
    # The G-buffer sees it, and nothing nearer.
    g = gbuffer(sc)
    zs = g.position[g.coverage][:, 2]
    assert zs.min() >= 1.803 - 1e-12 and zs.min() < 1.803 + 0.01


def test_glossy_blob_is_not_convex():
    """A convex solid holds every segment between two of its surface points; the blob's
    visible surface has pairs whose midpoint lies outside (F < 0)."""
    rng = fresh_rng("nonconvex")
    sc = load_scene("glossy-blob").with_resolution(96, 72)
    (blob,) = sc.objects
    g = gbuffer(sc)
    p = g.position[g.coverage]
    i, j = rng.integers(len(p), size=(2, 20000))
    outside = blob.value((p[i] + p[j]) / 2) < -1e-6
    assert outside.mean() > 0.01, f"only {outside.mean():.4f} of midpoints lie outside"
    # And the surface really is the object's: hits satisfy F = 0.
    np.testing.assert_array_less(np.abs(blob.value(p)), 1e-12)


def test_with_resolution_keeps_the_field_of_view():
    sc = load_scene("lambert-sphere")
    big = sc.with_resolution(sc.camera.width * 2, sc.camera.height * 2)
    corner = sc.camera.rays()[0, 0]
    # Pixel (0, 0) of the coarse image covers pixels 0..1 of the fine one: its centre is
    # the fine corner at (0.5, 0.5).
    K = big.camera.K
    ray = np.linalg.inv(K) @ np.array([0.5, 0.5, 1.0])
    np.testing.assert_allclose(ray / np.linalg.norm(ray), corner, atol=1e-12)


# --------------------------------------------------------------------------- TOML errors
BASE = """
i_max = 1.0
channels = 1
[camera]
width = 8
height = 6
fov_deg = 40.0
position = [0.0, 0.0, -1.0]
[grid]
q = [-1.0, 1.0]
r = [-1.0, 1.0]
spacing = 0.5
[[materials]]
name = "m"
color = [1.0, 1.0, 1.0]
brdf = { model = "lambert", rho = 0.3 }
[[objects]]
kind = "sphere"
material = "m"
center = [0.0, 0.0, 3.0]
radius = 1.0
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "scene.toml"
    p.write_text(text)
    return p


def test_the_base_scene_file_loads(tmp_path: Path):
    sc = load_scene(_write(tmp_path, BASE))
    assert sc.name == "scene" and sc.grid.nq == 5 and isinstance(sc.objects[0], Sphere)


@pytest.mark.parametrize(("old", "new", "words"), [
    ("i_max = 1.0\n", "", ("i_max", "missing")),
    ("radius = 1.0", "radius = -2.0", ("objects[0]", "radius", "> 0")),
    ('kind = "sphere"', 'kind = "torus"', ("objects[0].kind", "torus", "sphere")),
    ('material = "m"', 'material = "gold"', ("objects[0].material", "gold")),
    ("channels = 1", "channels = 2", ("channels", "2")),
    ("position = [0.0, 0.0, -1.0]", "position = [0.0, 0.0, 1.0]", ("camera.position", "<= 0")),
    ("spacing = 0.5", 'spacing = "wide"', ("grid.spacing", "number")),
    ("radius = 1.0", "radius = 1.0\nraduis = 2.0", ("objects[0].raduis", "not a known key")),
    ("center = [0.0, 0.0, 3.0]", "center = [0.0, 0.0, 0.5]", ("objects[0]", "z > 0")),
    ("brdf = { model = \"lambert\", rho = 0.3 }", "brdf = { model = \"phong\" }",
     ("materials[0].brdf", "phong")),
    ("q = [-1.0, 1.0]", "q = [1.0, -1.0]", ("grid.q", "min < max")),
    ("width = 8", "width = 8\nwidth = 9", ("not valid TOML",)),
])
def test_bad_scene_files_give_one_line_errors(tmp_path: Path, old, new, words):
    assert old in BASE
    path = _write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg, msg
    for w in words:
        assert w in msg, (w, msg)


def test_unknown_preset_and_missing_file_name_the_choices(tmp_path: Path):
    with pytest.raises(SceneError, match="glossy-blob"):
        load_scene("no-such-scene")
    with pytest.raises(SceneError, match="does not exist"):
        load_scene(tmp_path / "missing.toml")
    text = BASE.replace('kind = "sphere"', 'kind = "mesh"\nfile = "nope.obj"').replace(
        "center = [0.0, 0.0, 3.0]\nradius = 1.0\n", "")
    with pytest.raises(SceneError, match=r"objects\[0\]\.file.*nope\.obj"):
        load_scene(_write(tmp_path, text))


def test_every_object_kind_and_camera_form_loads_from_toml(tmp_path: Path):
    rng = fresh_rng("kinds")
    heights = rng.random((5, 7))
    np.save(tmp_path / "map.npy", heights)
    (tmp_path / "cube.obj").write_text(CUBE_OBJ)
    objects = """
[[objects]]
kind = "heightfield"
material = "m"
file = "map.npy"
size = [1.2, 0.8]
center = [-0.6, 0.0]
z_base = 3.0
scale = -0.2
[[objects]]
kind = "mesh"
material = "m"
file = "cube.obj"
scale = [0.3, 0.3, 0.2]
translate = [0.5, -0.2, 2.5]
[[objects]]
kind = "blob"
material = "m"
balls = [[0.0, 0.6, 3.0, 0.2, 1.0], [0.15, 0.6, 3.0, 0.2, 1.0]]
z_min = 2.25
[[objects]]
kind = "plane"
material = "m"
center = [0.0, 0.0, 4.0]
radius = 8.0
"""
    cam = ("fov_deg = 40.0\nposition = [0.0, 0.0, -1.0]",
           "fx = 30.0\ncx = 20.0\nposition = [0.0, 0.0, -1.0]\nlook_at = [0.0, 0.0, 3.0]")
    text = BASE.split("[[objects]]")[0].replace("width = 8", "width = 40").replace(
        "height = 6", "height = 30")
    for form in cam:
        sc = load_scene(_write(tmp_path, text.replace(
            "fov_deg = 40.0\nposition = [0.0, 0.0, -1.0]", form) + objects))
        hf, mesh, blob, plane = sc.objects
        assert isinstance(hf, HeightField) and isinstance(mesh, Mesh) and isinstance(blob, Blob)
        np.testing.assert_allclose(hf.surface(np.array([-1.2]), np.array([-0.4]))[0],
                                   3.0 - 0.2 * heights[0, 0], atol=1e-14)  # map corner
        assert mesh.z_range() == (2.5, 2.7)
        assert abs(blob.nearest_point()[2] - 2.25) < 1e-9
        assert plane.radius == 8.0
        g = gbuffer(sc)
        assert set(np.unique(g.material)) == {0} and g.coverage.all()
    assert sc.camera.K[0, 2] == 20.0 and sc.camera.K[1, 1] == 30.0
