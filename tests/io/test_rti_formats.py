"""The RTI formats rif writes and reads: .ptm, .rti and relight folders.

Each writer is checked byte by byte against the published description of its format
(cited per test), decoded here independently of rif's readers, and each reader is
checked by a round trip within the quantisation error the writer declares.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from PIL import Image

from rif.core.field import Field
from rif.core.lights import DirectionalLight
from rif.io.ptm import read_ptm, write_ptm
from rif.io.relight_web import read_relight, write_relight
from rif.io.rti import read_rti, write_rti
from rif.io.rtiformats import fitted_format, read_fitted
from rif.recover.baselines import BaselineFit, fit, ptm_basis
from rif.recover.basis_error import random_directions
from rif.recover.octahedral import BilinearFit, bilinear_basis, node_directions, resample_field
from tests.helpers import fresh_rng, random_field

GAIN = 255.0  # display units = 255 x the fit's values: greylevels with I_max = 1
# Float32 storage of the coefficients and of the header floats moves an evaluation by
# ~1e-7 relative; on values up to a few hundred greylevels that is < 1e-3.
FLOAT_SLACK = 1e-3


def smooth_field(rng, w=9, h=7) -> Field:
    """A field that looks like a capture: Lambertian pixels with random normals facing
    the camera and random albedo, at random depth, lit by the grid's point lights."""
    base = random_field(rng, nq=6, nr=5, w=w, h=h, depth=True)
    points = base.camera.C + base.depth[..., None] * base.camera.rays()
    n = np.concatenate([rng.normal(0, 0.4, (h, w, 2)), -np.ones((h, w, 1))], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    vec = base.grid.positions()[:, :, None, None, :] - points  # (nr, nq, h, w, 3)
    d2 = (vec ** 2).sum(-1)
    cos = np.maximum(0, (vec * n).sum(-1)) / np.sqrt(d2)
    albedo = rng.uniform(0.2, 1.0, (h, w, 3))
    samples = (cos / d2)[..., None] * albedo
    return Field(samples.astype(np.float32), base.grid, base.camera, float(samples.max()),
                 depth=base.depth)


def _fit(rng, model: str, h=7, w=9) -> BaselineFit:
    """A fit of a capture-like field (per-pixel directions from its depth)."""
    return fit(smooth_field(rng, w, h), model)


def _lights(rng, n=20):
    return random_directions(rng, n)


def _worst(a: BaselineFit, b: BaselineFit, lights, scale_a=255.0, scale_b=255.0) -> float:
    return max(float(np.abs(a.evaluate(x) * scale_a - b.evaluate(x) * scale_b).max())
               for x in lights)


def _ptm_header(data: bytes) -> tuple[list[str], int]:
    lines = data.split(b"\n", 6)
    return [x.decode() for x in lines[:6]], sum(len(x) + 1 for x in lines[:6])


@pytest.mark.parametrize("model", ["ptm-lrgb", "ptm-rgb"])
def test_ptm_bytes_follow_the_ptm_1_2_description(tmp_path, model):
    """Malzbender, Gelb, Wolters, "The PTM File Format" v1.2 (HP Labs, 2001): lines
    ``PTM_1.2``, ``PTM_FORMAT_LRGB|RGB``, width, height, 6 float scales, 6 integer biases;
    then bytes from the bottom row up: LRGB a0..a5 per pixel then R,G,B per pixel; RGB
    three blocks (R, G, B) of a0..a5 per pixel; ``a_i = (raw - bias_i) * scale_i``;
    ``L = a0 u^2 + a1 v^2 + a2 uv + a3 u + a4 v + a5``, LRGB colour ``L * RGB / 255``."""
    rng = fresh_rng("ptm-bytes")
    f = _fit(rng, model)
    h, w = f.coefficients.shape[:2]
    path = tmp_path / "x.ptm"
    facts = write_ptm(path, f, GAIN)
    data = path.read_bytes()
    lines, pos = _ptm_header(data)
    assert lines[:4] == ["PTM_1.2", f"PTM_FORMAT_{model[4:].upper()}", str(w), str(h)]
    scale = np.array([float(x) for x in lines[4].split()])
    bias = np.array([int(x) for x in lines[5].split()])
    assert scale.shape == bias.shape == (6,) and np.all((bias >= 0) & (bias <= 255))
    body = np.frombuffer(data[pos:], np.uint8)
    assert body.size == w * h * (9 if model == "ptm-lrgb" else 18)
    # Decode by the description alone, and evaluate at a light direction.
    d = np.array([0.3, -0.2, 0.93])
    b = ptm_basis(d)
    if model == "ptm-lrgb":
        a = (body[: w * h * 6].reshape(h, w, 6) - bias) * scale
        rgb = body[w * h * 6:].reshape(h, w, 3).astype(float)
        shown = (a @ b)[..., None] * rgb / 255.0
    else:
        a = (body.reshape(3, h, w, 6) - bias) * scale
        shown = np.moveaxis(a @ b, 0, -1)
    shown = shown[::-1]  # the file's first row is the image's bottom row
    expected = f.evaluate(DirectionalLight(tuple(d * [1, -1, -1]))) * GAIN
    err = np.abs(shown - expected).max()
    assert err <= facts["declared_error"] + FLOAT_SLACK, (model, err, facts["declared_error"])
    assert np.ptp(expected) > facts["declared_error"]  # not a flat image: the check can fail


def _rtiviewer_hsh(direction: np.ndarray) -> np.ndarray:
    """RTIViewer's nine HSH weights, written from the .rti description (theta, phi)."""
    x, y, z = direction / np.linalg.norm(direction)
    phi = math.atan2(y, x) % (2 * math.pi)
    ct = math.cos(math.acos(z))
    s = math.sqrt(ct - ct * ct)
    return np.array([
        1 / math.sqrt(2 * math.pi),
        math.sqrt(6 / math.pi) * math.cos(phi) * s,
        math.sqrt(3 / (2 * math.pi)) * (2 * ct - 1),
        math.sqrt(6 / math.pi) * math.sin(phi) * s,
        math.sqrt(30 / math.pi) * math.cos(2 * phi) * (ct * ct - ct),
        math.sqrt(30 / math.pi) * math.cos(phi) * (2 * ct - 1) * s,
        math.sqrt(5 / (2 * math.pi)) * (6 * ct * ct - 6 * ct + 1),
        math.sqrt(30 / math.pi) * math.sin(phi) * (2 * ct - 1) * s,
        math.sqrt(30 / math.pi) * math.sin(2 * phi) * (ct * ct - ct),
    ])


@pytest.mark.parametrize("model", ["hsh2", "hsh3"])
def test_rti_bytes_follow_the_hsh_description(tmp_path, model):
    """The HSH "universal" .rti of RTIBuilder/RTIViewer: ``#HSH1.2``, ``3`` (HSH),
    ``W H 3``, ``terms 2 1``; float32 scales[terms], biases[terms]; bytes from the top
    row, per pixel R terms, G terms, B terms; ``c = raw / 255 * scale + bias``, RTIViewer's
    HSH weights in theta/phi (written out independently here)."""
    rng = fresh_rng("rti-bytes")
    f = _fit(rng, model)
    h, w, _, k = f.coefficients.shape
    path = tmp_path / "x.rti"
    facts = write_rti(path, f, GAIN)
    data = path.read_bytes()
    head = f"#HSH1.2\n3\n{w} {h} 3\n{k} 2 1\n".encode()
    assert data.startswith(head)
    pos = len(head)
    scale = np.frombuffer(data, "<f4", k, pos)
    bias = np.frombuffer(data, "<f4", k, pos + 4 * k)
    raw = np.frombuffer(data, np.uint8, offset=pos + 8 * k)
    assert raw.size == w * h * 3 * k
    c = raw.reshape(h, w, 3, k) / 255.0 * scale + bias
    d = np.array([-0.25, 0.4, 0.88])
    shown = c @ _rtiviewer_hsh(d)[:k] * 255.0
    expected = f.evaluate(DirectionalLight(tuple(d * [1, -1, -1]))) * GAIN
    err = np.abs(shown - expected).max()
    assert err <= facts["declared_error"] + FLOAT_SLACK, (model, err, facts["declared_error"])
    assert np.ptp(expected) > facts["declared_error"]


def _relight_bilinear_weights(lx: float, ly: float, r: int) -> dict[int, float]:
    """relight's ``bilinear`` light weights (octahedral map rotated 45 degrees), written from
    its description: node index -> weight."""
    lz = math.sqrt(max(0.0, 1 - lx * lx - ly * ly))
    s = abs(lx) + abs(ly) + abs(lz)
    x, y = ((lx + ly) / s + 1) / 2 * (r - 1), ((ly - lx) / s + 1) / 2 * (r - 1)
    sx, sy = min(r - 2, max(0, math.floor(x))), min(r - 2, max(0, math.floor(y)))
    dx, dy = x - sx, y - sy
    return {sx + sy * r: (1 - dx) * (1 - dy), sx + 1 + sy * r: dx * (1 - dy),
            sx + (sy + 1) * r: (1 - dx) * dy, sx + 1 + (sy + 1) * r: dx * dy}


@pytest.mark.parametrize("model", ["ptm-lrgb", "hsh3", "bilinear"])
def test_relight_folder_follows_the_relight_layout(tmp_path, model):
    """relight/OpenLIME: ``info.json`` (width, height, format jpg, type, colorspace,
    nplanes, materials[0].scale/bias, lights; bilinear: resolution, basis) and
    ``plane_i.jpg`` holding planes 3i..3i+2; plane value ``(raw/255 - bias) * scale * 255``;
    ptm/lrgb planes 0-2 are RGB and the terms come in the order 1, x, y, x^2, xy, y^2;
    bilinear/mrgb: ``mean + sum_p plane_p * (basis_p - 127) / range_p`` over the four
    octahedral nodes around the light."""
    rng = fresh_rng("relight-layout")
    field = smooth_field(rng)
    f = resample_field(field, 5) if model == "bilinear" else fit(field, model)
    folder = tmp_path / "web"
    facts = write_relight(folder, f, GAIN, i_max=1.0, lights=np.zeros((2, 3)), nplanes=6)
    info = json.loads((folder / "info.json").read_text())
    kind, space = {"ptm-lrgb": ("ptm", "lrgb"), "hsh3": ("hsh", "rgb"),
                   "bilinear": ("bilinear", "mrgb")}[model]
    assert (info["type"], info["colorspace"], info["format"]) == (kind, space, "jpg")
    assert (info["width"], info["height"]) == (9, 7)
    n = info["nplanes"]
    assert n == {"ptm-lrgb": 9, "hsh3": 27, "bilinear": 6}[model]
    assert len(info["materials"][0]["scale"]) == len(info["materials"][0]["bias"]) == n
    assert sorted(p.name for p in folder.glob("plane_*.jpg")) == \
        [f"plane_{i}.jpg" for i in range((n - 1) // 3 + 1)]
    planes = np.concatenate([np.asarray(Image.open(folder / f"plane_{i}.jpg").convert("RGB"),
                                        float) for i in range((n - 1) // 3 + 1)], -1)[..., :n]
    sc, bi = np.array(info["materials"][0]["scale"]), np.array(info["materials"][0]["bias"])
    v = (planes / 255.0 - bi) * sc * 255.0
    lx, ly = 0.2, -0.35
    lz = math.sqrt(1 - lx * lx - ly * ly)
    if kind == "ptm":
        t = np.array([1, lx, ly, lx * lx, lx * ly, ly * ly])
        shown = (v[..., 3:9] @ t)[..., None] * planes[..., :3] / 255.0
    elif kind == "hsh":
        shown = np.einsum("hwtc,t->hwc", v.reshape(7, 9, 9, 3), _rtiviewer_hsh(
            np.array([lx, ly, lz])))
    else:
        r = info["resolution"]
        basis = np.array(info["basis"]).reshape(n + 1, r * r, 3)
        comp = (basis[1:] - 127.0) / np.array(info["materials"][0]["range"])[:, None, None]
        shown = np.zeros((7, 9, 3))
        for node, wgt in _relight_bilinear_weights(lx, ly, r).items():
            shown += wgt * (basis[0, node] + np.einsum("hwp,pc->hwc", v, comp[:, node]))
    reference = facts["compressed"] or f
    expected = reference.evaluate(DirectionalLight((lx, -ly, -lz))) * GAIN
    err = np.abs(shown - expected).max()
    assert err <= facts["declared_error"] + FLOAT_SLACK, (model, err, facts["declared_error"])
    assert np.ptp(expected) > facts["declared_error"]


@pytest.mark.parametrize("fmt,model", [("ptm", "ptm-lrgb"), ("ptm", "ptm-rgb"),
                                       ("rti", "hsh2"), ("rti", "hsh3"),
                                       ("relight", "ptm-lrgb"), ("relight", "ptm-rgb"),
                                       ("relight", "hsh2"), ("relight", "hsh3"),
                                       ("relight", "bilinear")])
def test_every_format_reads_back_within_its_declared_error(tmp_path, fmt, model):
    """Write, read back with rif's reader, evaluate at 20 random lights: the file's
    values differ from the basis it was written from by at most the declared error."""
    rng = fresh_rng(f"roundtrip-{fmt}-{model}")
    field = smooth_field(rng, 10, 8)
    f = resample_field(field, 6) if model == "bilinear" else fit(field, model)
    path = tmp_path / ("web" if fmt == "relight" else f"x.{fmt}")
    writer = {"ptm": write_ptm, "rti": write_rti}.get(fmt)
    facts = writer(path, f, GAIN) if writer else \
        write_relight(path, f, GAIN, i_max=1.0, lights=np.zeros((1, 3)))
    assert fitted_format(path) == fmt
    back = read_fitted(path)
    assert back.fit.model == model
    reference = facts.get("compressed") or f
    err = _worst(reference, back.fit, _lights(rng), 255.0, 255.0 / back.i_max)
    assert err <= facts["declared_error"] + FLOAT_SLACK, (fmt, model, err)


def test_readers_refuse_truncated_and_foreign_files(tmp_path):
    rng = fresh_rng("truncated")
    f = _fit(rng, "ptm-rgb")
    write_ptm(tmp_path / "x.ptm", f, GAIN)
    data = (tmp_path / "x.ptm").read_bytes()
    (tmp_path / "cut.ptm").write_bytes(data[:-10])
    with pytest.raises(ValueError, match="truncated"):
        read_ptm(tmp_path / "cut.ptm")
    (tmp_path / "x.rti").write_bytes(b"#PTM1.2\n1\n")
    with pytest.raises(ValueError, match="not an HSH"):
        read_rti(tmp_path / "x.rti")
    (tmp_path / "web").mkdir()
    (tmp_path / "web" / "info.json").write_text('{"type": "rbf", "colorspace": "rgb", '
                                                '"nplanes": 0, "materials": [{"scale": [], '
                                                '"bias": []}], "width": 1, "height": 1}')
    with pytest.raises(ValueError):
        read_relight(tmp_path / "web")


def test_relight_folder_replaces_an_old_one_whole(tmp_path):
    rng = fresh_rng("replace")
    folder = tmp_path / "web"
    folder.mkdir()
    (folder / "stale.txt").write_text("old")
    write_relight(folder, _fit(rng, "hsh2"), GAIN, i_max=1.0, lights=np.zeros((1, 3)))
    assert not (folder / "stale.txt").exists() and (folder / "info.json").is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["web"]  # no temporary folder left


def test_octahedral_nodes_and_weights():
    """A node's own direction puts all its weight on it (horizon nodes, moved inside by
    MIN_W, nearly); weights are 4 non-negative numbers summing to 1."""
    r = 7
    weights = bilinear_basis(node_directions(r), r)
    inner = [i + j * r for j in range(1, r - 1) for i in range(1, r - 1)
             if abs(i - 3) + abs(j - 3) < 3]
    assert np.allclose(weights[inner], np.eye(r * r)[inner], atol=1e-9)
    rng = fresh_rng("octahedral")
    d = rng.normal(size=(200, 3))
    d[:, 2] = np.abs(d[:, 2])
    w = bilinear_basis(d, r)
    assert np.allclose(w.sum(-1), 1) and (w >= 0).all() and ((w > 0).sum(-1) <= 4).all()


def test_directional_field_fit_uses_the_capture_directions():
    """A directional field whose samples are a PTM of the capture direction is fitted
    exactly: the grid (u, v) = (w_x/-w_z, w_y/-w_z) gives the directions."""
    rng = fresh_rng("directional-fit")
    base = random_field(rng, nq=5, nr=4, w=6, h=5, c=1)
    g = base.grid
    uu, vv = np.meshgrid(g.q, g.r)
    w = np.stack([uu, vv, -np.ones_like(uu)], -1)
    w /= np.linalg.norm(w, axis=-1, keepdims=True)
    local = w * [1, -1, -1]
    coef = rng.uniform(0.1, 1.0, (5, 6, 6))
    samples = np.einsum("hwk,jik->jihw", coef, ptm_basis(local))[..., None]
    field = Field(samples.astype(np.float32), g, base.camera, 1.0, light_kind="directional")
    f = fit(field, "ptm-rgb")
    assert f.direction_mode == "capture"
    assert np.allclose(f.coefficients[:, :, 0], coef, atol=1e-4)


def test_bilinear_resampling_of_a_directional_field_hits_its_samples():
    """At a capture direction that is also a grid node, the resampled value is the sample."""
    rng = fresh_rng("bilinear-directional")
    base = random_field(rng, nq=5, nr=5, w=4, h=3, c=3)
    grid = type(base.grid)(-1.0, 0.5, 5, -1.0, 0.5, 5)  # u, v in [-1, 1], includes (0, 0)
    field = Field(base.samples, grid, base.camera, 1.0, light_kind="directional")
    b = resample_field(field, 5)  # the centre node (2, 2) is the axis direction (0, 0, 1)
    assert isinstance(b, BilinearFit)
    assert np.allclose(b.coefficients[..., 2 + 2 * 5], field.samples[2, 2], atol=1e-6)
