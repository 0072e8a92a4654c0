"""`rif bench compress` on a small preset: its figures are consistent with themselves."""

import json

from app.cli import main


def test_bench_compress_small(capsys):
    rc = main(["bench", "compress", "--scene", "lambert-sphere", "--resolution", "16x12", "--frames", "1",
               "--max-added-error", "2", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    figures = json.loads(out)
    (preset,) = figures["presets"]
    assert preset["preset"] == "lambert-sphere" and set(preset["codecs"]) == {"dct", "lowrank"}
    assert preset["raw_half_bytes"] == preset["grid"][0] * preset["grid"][1] * 16 * 12 * 2
    for c in preset["codecs"].values():
        assert c["certificate"]["measured_max"] <= 2.0
        assert c["ratio_to_half"] == preset["raw_half_bytes"] / c["payload_bytes"]
        # one unit on-plane light, and an off-plane one whose gain is below 1 here
        assert c["relit_max_difference_greylevels"] <= c["certificate"]["measured_max"] + 1e-3
        assert set(c["relight_ms"]) == {"on_plane", "off_plane"}
    assert preset["smallest"] in preset["codecs"]
    rc = main(["bench", "compress", "--codec", "zip"])
    assert rc == 2
