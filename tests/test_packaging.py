"""The wheel ships its shaders and assets and runs when installed outside the checkout;
the CLI entry point works."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built from this checkout (``--no-deps``: only the build backend is fetched)."""
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(ROOT), "-w",
                    str(out)],
                   check=True, capture_output=True)
    (built,) = out.glob("rif-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    """A fresh venv outside the checkout with the wheel installed (``--no-deps``); its
    dependencies come from this interpreter's site-packages through a ``.pth`` path
    (plain paths: the editable install's own ``.pth`` hook is not run there)."""
    venv = tmp_path_factory.mktemp("venv")
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                          check=True, capture_output=True, text=True).stdout.strip()
    deps = [p for p in sys.path if p.endswith("site-packages")]
    Path(site, "rif_test_deps.pth").write_text("\n".join(deps) + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q",
                    "--no-deps", "--no-index", str(wheel)], check=True, capture_output=True)
    return venv


def _run_installed(venv: Path, args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    return subprocess.run([str(venv / "bin" / "rif"), *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


@pytest.mark.slow
def test_wheel_contains_shaders_assets_and_entry_point(wheel):
    shaders = sorted(p.relative_to(ROOT / "shaders").as_posix() for p in (ROOT / "shaders").rglob("*")
                     if p.suffix in (".glsl", ".vert", ".frag"))
    scenes = sorted(p.name for p in (ROOT / "assets" / "scenes").glob("*.toml"))
    assert shaders, "no GLSL sources in shaders/"
    names = set(zipfile.ZipFile(wheel).namelist())
    for rel in shaders:
        assert f"rif/shaders/{rel}" in names, rel
    for name in scenes:
        assert f"rif/assets/scenes/{name}" in names, name
    for module in ("app/commands/relight.py", "app/viewer/__init__.py", "rif/gl/relighter.py"):
        assert module in names, module
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "rif = app.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()


@pytest.mark.slow
def test_installed_wheel_runs_outside_the_checkout(installed, tmp_path):
    where = subprocess.run([str(installed / "bin" / "python"), "-c",
                            "import rif, rif.resources as r; print(rif.__file__); "
                            "print(r.resource_dir('assets')); print(r.resource_dir('shaders'))"],
                           capture_output=True, text=True, cwd=tmp_path, check=True).stdout.split()
    for path in where:
        assert Path(path).is_relative_to(installed), f"{path} is not the installed copy"
    out = _run_installed(installed, ["synth", "lambert-sphere", "--resolution", "16x12",
                                     "-o", "x.exr", "--json"], tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "x.exr").is_file()
    relit = _run_installed(installed, ["relight", "x.exr", "--light", "0.1,0.1", "--backend",
                                       "numpy", "-o", "n.exr"], tmp_path)
    assert relit.returncode == 0, relit.stderr


@pytest.mark.slow
def test_installed_wheel_relights_on_gl(installed, gl_ctx, tmp_path):
    """The installed copy finds its shaders: a GL relight (the ``gl_ctx`` fixture skips,
    or fails under CI=true, where there is no GL)."""
    made = _run_installed(installed, ["synth", "lambert-sphere", "--resolution", "16x12",
                                      "-o", "x.exr"], tmp_path)
    assert made.returncode == 0, made.stderr
    out = _run_installed(installed, ["relight", "x.exr", "--light", "0.1,0.1", "--light",
                                     "0.2,-0.1,-0.5", "--backend", "gl", "-o", "g.exr",
                                     "--json"], tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["backend"] == "gl"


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
