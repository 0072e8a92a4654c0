"""The installed package ships its shaders and assets, and the CLI entry point works."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_wheel_contains_shaders_assets_and_entry_point(tmp_path):
    shaders = sorted(p.relative_to(ROOT / "shaders").as_posix() for p in (ROOT / "shaders").rglob("*")
                     if p.suffix in (".glsl", ".vert", ".frag"))
    scenes = sorted(p.name for p in (ROOT / "assets" / "scenes").glob("*.toml"))
    assert shaders, "no GLSL sources in shaders/"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(ROOT), "-w", str(tmp_path)],
                   check=True, capture_output=True)
    (wheel,) = tmp_path.glob("rif-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for rel in shaders:
        assert f"rif/shaders/{rel}" in names, rel
    for name in scenes:
        assert f"rif/assets/scenes/{name}" in names, name
    for module in ("app/commands/relight.py", "app/viewer/__init__.py", "rif/gl/relighter.py"):
        assert module in names, module
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "rif = app.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()


def test_console_script_help_and_usage_error():
    exe = Path(sys.executable).parent / "rif"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "app.cli"]
    ok = subprocess.run([*cmd, "--help"], capture_output=True, text=True)
    assert ok.returncode == 0 and "relight" in ok.stdout
    bad = subprocess.run([*cmd, "relight"], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_import_rif_pulls_no_gl_window_or_gui():
    code = ("import sys, rif, rif.core.relight, rif.io.fieldfile, rif.core.metrics; "
            "bad = [m for m in ('moderngl', 'glfw', 'imgui_bundle', 'glcontext') if m in sys.modules]; "
            "print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr
