"""The core runs without the optional extras; the commands that need one say which.

A subprocess hides glfw, imgui-bundle and matplotlib (an import hook that makes them
unimportable, as if not installed), then runs headless commands and the viewer.
"""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HIDDEN = ("glfw", "imgui_bundle", "matplotlib")

PRELUDE = textwrap.dedent(f"""
    import importlib.abc, importlib.util, sys
    HIDDEN = {HIDDEN!r}
    class Hide(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in HIDDEN:
                raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
            return None
    sys.meta_path.insert(0, Hide())
    _find = importlib.util.find_spec
    importlib.util.find_spec = lambda name, *a: None if name.split(".")[0] in HIDDEN else _find(name, *a)
    from app.cli import main
""")


def _run(body: str, tmp_path: Path) -> subprocess.CompletedProcess:
    code = PRELUDE + textwrap.dedent(body)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300, env=None)


def test_headless_commands_run_without_the_extras(tmp_path):
    out = _run(f"""
        import sys
        rcs = [main(["synth", "lambert-sphere", "--resolution", "16x12", "-o", "f.exr"]),
               main(["relight", "f.exr", "--light", "0.1,0.1", "--backend", "numpy", "-o", "r.exr"]),
               main(["bound", "--brdf", "lambert:0.3", "--zmin", "1.5", "--json"])]
        print("RCS", rcs)
        print("LOADED", sorted(m for m in {HIDDEN!r} if m in sys.modules))
    """, tmp_path)
    assert "RCS [0, 0, 0]" in out.stdout, out.stdout + out.stderr
    assert "LOADED []" in out.stdout, out.stdout
    assert (tmp_path / "r.exr").is_file()


def test_viewer_and_plots_name_their_extra(tmp_path):
    out = _run("""
        import json
        rcs = [main(["synth", "lambert-sphere", "--resolution", "16x12", "-o", "f.exr"]),
               main(["view", "f.exr"])]
        from app.bench import plots
        try:
            plots.pyplot()
            plotted = "imported"
        except Exception as exc:
            plotted = str(exc)
        print(json.dumps({"rcs": rcs, "plots": plotted}))
    """, tmp_path)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["rcs"] == [0, 1], out.stderr
    assert "pip install 'rif[viewer]'" in out.stderr and "Traceback" not in out.stderr
    assert "pip install 'rif[bench]'" in result["plots"]
