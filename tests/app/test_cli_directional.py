"""Directional fields through the CLI: ``rif synth --light-kind directional`` (spacing
from ``rif bound --light-kind directional``), ``rif info``, ``rif relight`` without depth
(NumPy backend; the GL side is tests/gl/test_gl_directional.py) against float64 truth,
``rif depth``'s refusal and why it must refuse (the scale ambiguity), bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from app.cli import main
from rif.core.directional import coords_direction
from rif.core.field import LightGrid
from rif.core.lights import DirectionalLight
from rif.io.fieldfile import read_field
from rif.io.images import read_image
from rif.scenes.scene import gbuffer, load_scene
from rif.scenes.truth import exposure, synthesize

from tests.helpers import fresh_rng

ROOT = Path(__file__).resolve().parents[2]


def _json(capsys, argv) -> dict:
    capsys.readouterr()
    assert main([*argv, "--json"]) == 0, argv
    return json.loads(capsys.readouterr().out)


def test_synth_info_relight_and_bound_on_a_directional_field(tmp_path, capsys):
    rng = fresh_rng("cli-directional")
    path = tmp_path / "dir.exr"
    synth = _json(capsys, ["synth", "lambert-sphere", "--light-kind", "directional",
                           "--resolution", "40x30", "-o", str(path)])
    bound = _json(capsys, ["bound", "--scene", "lambert-sphere", "--light-kind", "directional"])
    assert synth["light_kind"] == "directional" and synth["spacing_rule"] == "auto"
    assert synth["i_max"] == bound["i_max"]
    assert synth["grid"]["dq"] <= bound["du_2d"] and synth["grid"]["dr"] <= bound["du_2d"]
    assert np.isclose(bound["B2_u"], 0.25, rtol=1e-6)  # Lambert: rho, exactly
    info = _json(capsys, ["info", str(path)])
    assert info["light_kind"] == "directional"
    capsys.readouterr()
    assert main(["info", str(path)]) == 0
    assert "directional" in capsys.readouterr().out
    field = read_field(path)
    g = field.grid
    u, v = rng.uniform(*g.q_range), rng.uniform(*g.r_range)
    w = coords_direction(u, v)
    out = tmp_path / "relit.exr"
    spec = ",".join(repr(float(x)) for x in w) + ":0.8"
    relit = _json(capsys, ["relight", str(path), "--directional", spec, "--backend", "numpy",
                           "--dtype", "float64", "-o", str(out)])
    assert relit["depth"] is None and relit["field_kind"] == "directional"
    scene = load_scene("lambert-sphere").with_resolution(40, 30)
    gbuf = gbuffer(scene)
    truth = exposure(scene, gbuf, [DirectionalLight(tuple(w), 0.8)])
    image, _ = read_image(out)
    grey = np.abs(image - truth)[..., 0] * 255 / field.i_max
    # Eq. (1) holds where E is smooth over the cell: N·w is linear in (u, v), so the
    # cell is lit where its four corners are; the shadow edge is a kink (O(du) there).
    i0, j0 = min(int((u - g.q0) / g.dq), g.nq - 2), min(int((v - g.r0) / g.dr), g.nr - 2)
    smooth = gbuf.coverage.copy()
    for di in (0, 1):
        for dj in (0, 1):
            corner = coords_direction(g.q[i0 + di], g.r[j0 + dj])
            smooth &= gbuf.normal @ corner > 0
    print(f"du {g.dq:.4g}: max error {grey[smooth].max():.3g} greylevels where smooth, "
          f"{grey.max():.3g} with the shadow edge, at (u, v) = ({u:.3f}, {v:.3f})")
    assert 0 < grey[smooth].max() <= 16 * 0.8  # the tolerance the spacing was chosen for


def test_bound_of_a_directional_brdf_needs_no_zmin(capsys):
    out = _json(capsys, ["bound", "--brdf", "lambert:0.25", "--light-kind", "directional",
                         "--imax", "0.5"])
    eps = 16 / 255 * 0.5
    assert np.isclose(out["B2_u"], 0.25, rtol=1e-6) and out["light_kind"] == "directional"
    assert np.isclose(out["du_2d"], np.sqrt(8 * eps / (out["B2_u"] + out["B2_v"])))
    assert np.isclose(out["B2_tilde"], 0.75, rtol=1e-6)  # the point B2 at depth 1: 3 rho
    capsys.readouterr()
    assert main(["bound", "--brdf", "lambert", "--light-kind", "point"]) == 2  # needs --zmin
    assert "--zmin" in capsys.readouterr().err


def test_depth_refuses_a_directional_field_in_one_line(tmp_path, capsys):
    path = tmp_path / "dir.exr"
    assert main(["synth", "lambert-sphere", "--light-kind", "directional", "--resolution",
                 "16x12", "--spacing", "0.5", "-o", str(path)]) == 0
    out = tmp_path / "depth.exr"
    capsys.readouterr()
    assert main(["depth", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "directional field" in err and "\n" not in err and not out.exists()


def test_a_directional_field_does_not_determine_depth(tmp_path):
    """The reason `rif depth` refuses: the sphere scaled by 2 about the camera has the
    same image, the same normals per pixel, twice the depth, and the same directional
    field; its point-light fields differ."""
    text = (ROOT / "assets" / "scenes" / "lambert-sphere.toml").read_text()
    near = load_scene("lambert-sphere").with_resolution(24, 18)
    assert "center = [0.0, 0.0, 3.0]" in text and "radius = 1.0" in text
    scaled = tmp_path / "far.toml"
    scaled.write_text(text.replace("center = [0.0, 0.0, 3.0]", "center = [0.0, 0.0, 7.0]")
                      .replace("radius = 1.0", "radius = 2.0"))  # camera at z = -1
    far = load_scene(scaled).with_resolution(24, 18)
    grid = LightGrid(-0.6, 0.3, 5, -0.6, 0.3, 5)
    a, b = (synthesize(s, grid=grid, progress=False, light_kind="directional") for s in (near, far))
    seen = np.isfinite(a.depth)
    assert np.array_equal(seen, np.isfinite(b.depth)) and seen.sum() > 50
    np.testing.assert_allclose(b.depth[seen], 2 * a.depth[seen], rtol=1e-5)
    np.testing.assert_allclose(b.samples, a.samples, rtol=1e-5, atol=1e-7)
    pa, pb = (synthesize(s, grid=grid, progress=False) for s in (near, far))
    assert np.abs(pa.samples - pb.samples).max() > 0.1 * pa.samples.max()


def test_bad_directional_options_exit_2(tmp_path, capsys):
    out = str(tmp_path / "f.exr")
    for argv in (["synth", "lambert-sphere", "--light-kind", "directional", "--uv-range", "1,0,0,1"],
                 ["synth", "lambert-sphere", "--uv-range", "0,1,0,1"],
                 ["synth", "lambert-sphere", "--light-kind", "directional", "--backend", "gl"]):
        capsys.readouterr()
        assert main([*argv, "-o", out]) == 2, argv
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
        assert not Path(out).exists()
