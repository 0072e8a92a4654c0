"""``rif bound``: JSON keys, figures consistent with the library, bad input -> exit 2."""

from __future__ import annotations

import json
import math

import pytest

from app.cli import main
from rif.theory import sampling as sm
from rif.theory.brdf import parse_brdf
from tests.helpers import fresh_rng

KEYS = ("B2_numeric", "B2_r_numeric", "B2_analytic", "argmax", "dq_paper", "dq_2d", "dtheta",
        "B0", "B1", "depth_error_bound", "depth_layers", "B0_numeric", "B1_numeric",
        "tolerance", "i_max", "eps", "z_min", "seconds")
LAMBERT_REL = 1e-4  # required: the Lambertian B2 = 3 rho0 / z^4 to 1e-4


def _json(capsys, argv: list[str]) -> dict:
    capsys.readouterr()  # drop what came before (the seed line)
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_json_keys_and_lambert_figures(capsys):
    rng = fresh_rng("cli-lambert")
    rho, z, tol, imax = rng.uniform(0.05, 0.3), rng.uniform(0.5, 3), rng.uniform(4, 32), \
        rng.uniform(0.2, 3)
    f = _json(capsys, ["bound", "--brdf", f"lambert:{rho!r}", "--zmin", repr(z), "--tolerance",
                       repr(tol), "--imax", repr(imax), "--any-view", "--json"])
    assert all(k in f for k in KEYS), sorted(set(KEYS) - set(f))
    exact = 3 * rho / z**4
    assert abs(f["B2_numeric"] / exact - 1) < LAMBERT_REL
    assert abs(f["B2_r_numeric"] / exact - 1) < LAMBERT_REL
    assert f["B2_analytic"] == pytest.approx(exact, rel=1e-15)
    eps = tol / 255 * imax
    assert f["eps"] == pytest.approx(eps, rel=1e-15)
    assert f["dq_paper"] == pytest.approx(math.sqrt(8 * eps / exact), rel=LAMBERT_REL)
    assert f["dq_2d"] == pytest.approx(math.sqrt(4 * eps / exact), rel=LAMBERT_REL)
    # Sec. 7: dq / z_min for a point light of intensity z_min^2 (dq scales as I_l^-1/2)
    assert f["dtheta"] == pytest.approx(f["dq_paper"] / z / z, rel=1e-12)
    assert (f["B0"], f["B1"]) == (rho, 2 * rho)
    assert f["depth_error_bound"] == pytest.approx(27 * z**3 * eps / (4 * (3 * rho + 2 * rho)),
                                                   rel=LAMBERT_REL)
    assert isinstance(f["depth_layers"], list) and f["depth_layers"][0]["z"] == pytest.approx(z)
    assert f["argmax"]["axis"] in ("q", "r") and len(f["argmax"]["normal"]) == 3


def test_modified_bound_and_table_output(capsys):
    f1 = _json(capsys, ["bound", "--brdf", "lambert:0.2", "--zmin", "1.5", "--json"])
    f3 = _json(capsys, ["bound", "--brdf", "lambert:0.2", "--zmin", "1.5", "--modified",
                        "--json"])
    assert f3["depth_error_bound"] == pytest.approx(3 * f1["depth_error_bound"], rel=1e-12)
    assert main(["bound", "--brdf", "lambert:0.2", "--zmin", "1.5"]) == 0
    text = capsys.readouterr().out
    for label in ("B2 numeric", "dq = dr, 2D-safe", "dq, Eq. (3)", "depth layers", "I_max 1"):
        assert label in text, label
    assert "default" in text  # the default I_max is stated


def test_lafortune_spec_matches_library(capsys):
    spec = "lafortune:-1,-1,0.95,12;-0.9,-0.9,1,30+d:0.05"
    f = _json(capsys, ["bound", "--brdf", spec, "--zmin", "1.2", "--json"])
    lib = sm.bound(parse_brdf(spec), 1.2, views=sm.ViewCone((0, 0, -1.0), math.radians(25)))
    assert f["B2_numeric"] == pytest.approx(lib.b2.B2, rel=1e-12)
    assert f["B2_numeric"] <= f["B2_analytic"] == pytest.approx(sm.b2_eq4(parse_brdf(spec), 1.2))
    assert f["B2_numeric"] <= f["B2_eq2"]
    assert f["B0_numeric"] <= f["B0"] and f["B1_numeric"] <= f["B1"]
    assert f["converged"] is True


def test_scene_mode(capsys):
    # lambert-sphere: rho 0.25 (colour 1), a unit sphere centred at z = 3, the camera on the axis,
    # so z_min is the pole's z = 2 (the pixel rays nearest the axis miss the pole by half a
    # pixel, ~0.013 at distance 3: z rises by ~0.013^2 / 2 < 1e-4) and I_max is the preset's 0.06.
    f = _json(capsys, ["bound", "--scene", "lambert-sphere", "--json"])
    assert f["z_min"] == pytest.approx(2.0, abs=1e-4) and f["z_min"] >= 2.0
    assert f["i_max"] == 0.06
    assert abs(f["B2_numeric"] / (3 * 0.25 / f["z_min"] ** 4) - 1) < LAMBERT_REL


def test_depth_layer_note_when_the_layers_do_not_fit(capsys):
    # Lambert rho 0.2 at z_min 1.5, I_max 0.05, 1 greylevel: 83 layers; 10 are not enough: the
    # table is dropped and a note says why, in the text and in the JSON.
    argv = ["bound", "--brdf", "lambert:0.2", "--zmin", "1.5", "--imax", "0.05", "--tolerance", "1"]
    f = _json(capsys, [*argv, "--max-layers", "10", "--json"])
    assert not f["depth_layers"]
    notes = [n for n in f["notes"] if "over max_layers = 10" in n]
    assert len(notes) == 1 and "raise max_layers" in notes[0], f["notes"]
    assert main([*argv, "--max-layers", "10"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert f"note: {notes[0]}" in lines
    assert any(x.startswith("depth layers") and x.rstrip().endswith("  0") for x in lines), lines
    plain = _json(capsys, [*argv, "--json"])
    assert len(plain["depth_layers"]) > 10 and not any("max_layers" in n for n in plain["notes"])


@pytest.mark.parametrize("argv", [
    ["bound", "--brdf", "nonsense:1", "--zmin", "1"],
    ["bound", "--brdf", "lambert:0.3"],
    ["bound", "--brdf", "lambert:0.3", "--zmin", "-2"],
    ["bound", "--brdf", "lambert:0.3", "--zmin", "nan"],
    ["bound", "--brdf", "lambert:0.3", "--zmin", "1", "--tolerance", "0"],
    ["bound", "--brdf", "lambert:0.3", "--zmin", "1", "--imax", "-1"],
    ["bound", "--brdf", "lambert:0.3", "--zmin", "1", "--view-cone", "95"],
    ["bound", "--scene", "lambert-sphere", "--zmin", "1"],
    ["bound", "--scene", "no-such-scene"],
    ["bound", "--brdf", "lambert:0.3", "--scene", "lambert-sphere"],
    ["bound"],
])
def test_bad_input_exits_2_with_one_line(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err and "error" in err[-1]
    assert len([x for x in err if "error" in x]) == 1
