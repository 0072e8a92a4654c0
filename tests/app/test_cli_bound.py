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
    f = _json(capsys, ["bound", "--scene", "lambert-sphere", "--json"])
    from rif.scenes.scene import gbuffer, load_scene

    sc = load_scene("lambert-sphere")
    _, z_min, _ = sm.scene_inputs(sc, gbuffer(sc))
    assert f["z_min"] == z_min and f["i_max"] == sc.i_max
    rho = sc.materials[0].brdf.rho * sc.materials[0].factor(sc.channels).max()
    assert abs(f["B2_numeric"] / (3 * rho / z_min**4) - 1) < LAMBERT_REL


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
