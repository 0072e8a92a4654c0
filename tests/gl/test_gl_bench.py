"""`rif bench gpu`: the JSON it prints has the issue's keys and consistent figures
(a smoke run; the figures themselves are never asserted)."""

import json

from app.cli import main


def test_bench_gpu_json_keys_and_ratios(gl_ctx, capsys):
    assert main(["bench", "gpu", "--quick", "--json", "--frames", "2", "--field", "synthetic"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["field"] == "synthetic" and out["resolution"] == [128, 128]
    assert out["bandwidth_gbs"] > 0 and out["floor_ms"] > 0
    keys = {"backend", "variant", "precision", "lights", "ms", "ratio_to_floor", "floor_ms",
            "bytes"}
    combos = set()
    for case in out["cases"]:
        assert keys <= set(case), case
        assert case["ms"] > 0
        assert abs(case["ratio_to_floor"] - case["ms"] / case["floor_ms"]) <= 1e-9 * case["ms"]
        bps = 2 if case["precision"] == "half" else 4
        assert case["bytes"] == 4 * case["lights"] * 128 * 128 * 3 * bps
        combos.add((case["backend"], case["variant"], case["precision"], case["lights"]))
    assert len(combos) == 2 * 2 * 3 + 3  # GL: precision x variant x lights; NumPy: lights
    assert set(out["goals"]["ms_16_over_1_lights"]) >= {"gl-hardware-half", "numpy-reference-float"}


def test_bench_without_a_subcommand_is_a_usage_error(capsys):
    assert main(["bench"]) == 2
    assert "gpu" in capsys.readouterr().err
