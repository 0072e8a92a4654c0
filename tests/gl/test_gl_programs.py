"""GLSL sources: includes, #define specialisation, #line mapping, caches, packaging."""

import re
import tomllib
from fnmatch import fnmatch
from pathlib import Path

import pytest

from rif.gl.programs import (
    LINE_BLOCK,
    ShaderError,
    build_program,
    get_program,
    load_source,
    source_from_text,
    specialise,
)
from rif.resources import resource_dir

ROOT = Path(__file__).resolve().parents[2]
SHADERS = resource_dir("shaders")
PROGRAM_FILES = sorted(p.name for p in SHADERS.iterdir() if p.suffix in (".vert", ".frag"))
INCLUDES = sorted(p.relative_to(SHADERS).as_posix() for p in (SHADERS / "include").glob("*.glsl"))
VERTEX, FRAGMENT = "fullscreen.vert", "relight.frag"


def _host(include: str) -> str:
    return (f'#version 330 core\n#include "{include}"\n'
            "out vec4 f_out;\nvoid main() { f_out = vec4(0.0); }\n")


def test_every_file_starts_right_and_declares_its_defines_once():
    assert PROGRAM_FILES and INCLUDES
    for name in PROGRAM_FILES:
        assert (SHADERS / name).read_text().splitlines()[0] == "#version 330 core", name
    for name in INCLUDES:
        text = (SHADERS / name).read_text()
        assert "#version" not in text, f"{name}: includes have no #version"
        for line in text.splitlines():
            if line.startswith("#define"):  # a specialisation point: NAME, integer default
                assert re.fullmatch(r"#define [A-Z][A-Z0-9_]* -?\d+\s*(//.*)?", line), (
                    f"{name}: {line!r}")


def test_every_program_links_with_its_defaults(gl_ctx):
    # A fragment shader pairs with the vertex shader of its own name, else the
    # full-screen triangle.
    for fragment in (n for n in PROGRAM_FILES if n.endswith(".frag")):
        vertex = fragment.removesuffix(".frag") + ".vert"
        vertex = vertex if vertex in PROGRAM_FILES else VERTEX
        build_program(gl_ctx, load_source(vertex), load_source(fragment)).release()


@pytest.mark.parametrize("include", INCLUDES)
def test_every_include_compiles_as_is(gl_ctx, include):
    host = source_from_text("host.frag", _host(include))
    program = build_program(gl_ctx, load_source(VERTEX), host)
    program.release()


def test_includes_are_spliced_once_between_line_directives():
    used = set()
    for program in PROGRAM_FILES:
        src = load_source(program)
        assert src.files[0] == program
        assert len(set(src.files)) == len(src.files), f"{program}: a file spliced twice"
        for number, name in enumerate(src.files[1:], start=1):
            assert f"#line {number * LINE_BLOCK + 1} {number}" in src.lines, name
        assert not any(line.lstrip().startswith("#include") for line in src.lines)
        used |= set(src.files[1:])
    assert set(INCLUDES) <= used, f"includes no program uses: {set(INCLUDES) - used}"
    relight_files = set(load_source(FRAGMENT).files)
    assert {"include/qr_fetch.glsl", "include/lights_onplane.glsl"} <= relight_files


def test_override_injects_after_version_and_keeps_line_numbers():
    src = load_source(FRAGMENT)
    text = specialise(src, {"CHANNELS": 1, "MAX_LIGHTS": 8})
    lines = text.splitlines()
    assert lines[:4] == ["#version 330 core", "#define CHANNELS 1", "#define MAX_LIGHTS 8",
                         "#line 2 0"]
    rest = lines[4:]
    assert len(rest) == len(src.lines) - 1
    assert not any(re.match(r"\s*#define (CHANNELS|MAX_LIGHTS)\b", x) for x in rest)
    assert specialise(src).splitlines() == list(src.lines)  # no override, no change


def test_unknown_or_malformed_defines_are_errors(gl_ctx):
    with pytest.raises(ShaderError, match="NO_SUCH_FEATURE"):
        get_program(gl_ctx, VERTEX, FRAGMENT, {"NO_SUCH_FEATURE": 1})
    with pytest.raises(ShaderError, match="integer"):
        get_program(gl_ctx, VERTEX, FRAGMENT, {"VARIANT_EXACT": "maybe"})
    with pytest.raises(ShaderError, match="single token"):
        specialise(load_source(FRAGMENT), {"CHANNELS": "1 + 2"})


def test_driver_errors_name_the_include_file_and_line(gl_ctx):
    # MAX_LIGHTS 0 makes a zero-sized uniform array, declared in include/lights.glsl.
    lines = (SHADERS / "include" / "lights.glsl").read_text().splitlines()
    where = next(n for n, x in enumerate(lines, 1) if "u_light_position[MAX_LIGHTS]" in x)
    with pytest.raises(ShaderError) as err:
        get_program(gl_ctx, VERTEX, FRAGMENT, {"MAX_LIGHTS": 0})
    assert f"include/lights.glsl:{where}(" in str(err.value), str(err.value)


def test_programs_are_cached_per_context_and_defines(gl_ctx):
    a = get_program(gl_ctx, VERTEX, FRAGMENT, {"CHANNELS": 1, "POLICY_ZERO": True})
    assert get_program(gl_ctx, VERTEX, FRAGMENT, {"POLICY_ZERO": 1, "CHANNELS": 1}) is a
    assert get_program(gl_ctx, VERTEX, FRAGMENT, {"CHANNELS": 3, "POLICY_ZERO": 1}) is not a
    assert load_source(FRAGMENT) is load_source(FRAGMENT)


def test_package_data_globs_cover_every_shader_file():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    globs = config["tool"]["setuptools"]["package-data"]["rif.shaders"]
    for path in SHADERS.rglob("*"):
        if path.is_file():
            rel = path.relative_to(SHADERS).as_posix()
            assert any(fnmatch(rel, g) and rel.count("/") == g.count("/") for g in globs), rel
