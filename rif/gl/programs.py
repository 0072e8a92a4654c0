"""GLSL sources and programs: ``#include``, ``#define`` specialisation, caches.

Conventions (docs/design.md, "Shaders"):

- Every file under ``shaders/`` is GLSL 330 core. A program file (``*.vert``,
  ``*.frag``) has ``#version 330 core`` on line 1; an include (``include/*.glsl``)
  has no ``#version`` and is spliced in by ``#include "include/name.glsl"``.
  Each file is spliced at most once per program (an include may include what it
  needs), between ``#line`` directives, so a driver message points at the right
  file and line. File ``N`` of ``ShaderSource.files`` gets source-string number ``N``
  *and* line numbers ``N * LINE_BLOCK + line``: Mesa reports semantic errors with
  source string 0, so the line number alone must say which file it is. Messages are
  rewritten to ``file:line``.
- Every specialisation point is a ``#define NAME default`` line; with no overrides
  every file compiles as it is. An override is injected right after ``#version``
  (``#define NAME value``), followed by ``#line 2 0``; the default line it replaces
  becomes a comment, so every line keeps its number. Overriding a name that is not
  a specialisation point of the program is an error, not ignored.
- Sources are cached by name, programs by ``(context, vertex, fragment, defines)``.
"""

from __future__ import annotations

import re
import weakref
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING

from rif.resources import resource_dir

if TYPE_CHECKING:
    import moderngl

VERSION_LINE = "#version 330 core"
_INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"\s*(//.*)?$')
_DEFINE = re.compile(r"^\s*#\s*define\s+([A-Z][A-Z0-9_]*)\s+([A-Za-z0-9_.+-]+)\s*(//.*)?$")
_VALUE = re.compile(r"^[A-Za-z0-9_.+-]+$")
_MESSAGE_SOURCE = re.compile(r"(?m)^(\d+):(\d+)\(")
_INTEGER = re.compile(r"^[+-]?\d+$")
_UNIFORM = re.compile(r"(?m)^\s*uniform\s+\w+\s+(\w+)")
LINE_BLOCK = 10000  # line numbers of file N are N * LINE_BLOCK + line


class ShaderError(RuntimeError):
    """A shader that cannot be loaded, specialised, compiled or linked."""


@dataclass(frozen=True)
class ShaderSource:
    """One program file with its includes spliced in.

    Attributes
    ----------
    name : the file, relative to ``shaders/``.
    lines : the flattened source, one string per line (``#line`` directives included).
    files : file names by GLSL source-string number (0 is ``name`` itself).
    defaults : each specialisation point's default value.
    define_lines : each specialisation point's index in ``lines``.
    """

    name: str
    lines: tuple[str, ...]
    files: tuple[str, ...]
    defaults: Mapping[str, str]
    define_lines: Mapping[str, int]


def _read(name: str) -> list[str]:
    path = resource_dir("shaders") / name
    if not path.is_file():
        raise ShaderError(f"shader {name!r} not found in {resource_dir('shaders')}")
    return path.read_text(encoding="utf-8").splitlines()


@cache
def load_source(name: str) -> ShaderSource:
    """The program file ``name`` (relative to ``shaders/``), includes spliced in."""
    return source_from_text(name, "\n".join(_read(name)))


def source_from_text(name: str, text: str) -> ShaderSource:
    """A program from GLSL ``text`` (its ``#include`` names are under ``shaders/``)."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != VERSION_LINE:
        raise ShaderError(f"shader {name} must start with {VERSION_LINE!r}")
    out: list[str] = [lines[0]]
    files: list[str] = [name]
    _splice(lines[1:], 0, 2, files, out)
    defaults: dict[str, str] = {}
    where: dict[str, int] = {}
    for index, line in enumerate(out):
        m = _DEFINE.match(line)
        if m:
            if m.group(1) in defaults:
                raise ShaderError(
                    f"shader {name}: specialisation point {m.group(1)} is defined twice"
                )
            defaults[m.group(1)] = m.group(2)
            where[m.group(1)] = index
    return ShaderSource(name, tuple(out), tuple(files), defaults, where)


def _splice(lines: list[str], file_no: int, first_line: int, files: list[str], out: list[str]):
    """Append ``lines`` (file ``files[file_no]`` from line ``first_line``) to ``out``."""
    for n, line in enumerate(lines, start=first_line):
        m = _INCLUDE.match(line)
        if not m:
            out.append(line)
            continue
        name = m.group(1)
        if name in files:  # spliced once per program
            out.append(f"// {name} already included")
            continue
        body = _read(name)
        if any(x.strip().startswith("#version") for x in body):
            raise ShaderError(f"include {name} must not have a #version line")
        if len(body) >= LINE_BLOCK:
            raise ShaderError(f"include {name} has more than {LINE_BLOCK - 1} lines")
        files.append(name)
        number = len(files) - 1
        out.append(f"#line {number * LINE_BLOCK + 1} {number}")
        _splice(body, number, 1, files, out)
        out.append(f"#line {file_no * LINE_BLOCK + n + 1} {file_no}")


def specialise(source: ShaderSource, defines: Mapping[str, int | str] | None = None) -> str:
    """The GLSL text of ``source`` with ``defines`` overriding its defaults.

    Raises
    ------
    ShaderError : a name that is not a specialisation point, or a value that is not
        a single GLSL token.
    """
    defines = dict(defines or {})
    unknown = sorted(set(defines) - set(source.defaults))
    if unknown:
        raise ShaderError(
            f"{source.name} has no specialisation point {', '.join(unknown)}; "
            f"its #defines are {', '.join(sorted(source.defaults)) or 'none'}"
        )
    lines = list(source.lines)
    injected = []
    for name, value in sorted(defines.items()):
        value = _token(value)
        if not _VALUE.match(value):
            raise ShaderError(f"{source.name}: #define {name} needs a single token, not {value!r}")
        if _INTEGER.match(source.defaults[name]) and not _INTEGER.match(value):
            raise ShaderError(f"{source.name}: #define {name} takes an integer, not {value!r}")
        injected.append(f"#define {name} {value}")
        lines[source.define_lines[name]] = f"// {name} = {value} (specialised)"
    if injected:
        lines[1:1] = [*injected, "#line 2 0"]
    return "\n".join(lines) + "\n"


def _token(value: int | str) -> str:
    return str(int(value)) if isinstance(value, bool) else str(value)


_PROGRAMS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def get_program(
    ctx: moderngl.Context,
    vertex: str,
    fragment: str,
    defines: Mapping[str, int | str] | None = None,
) -> moderngl.Program:
    """The program of ``vertex`` + ``fragment`` (names under ``shaders/``), specialised.

    ``defines`` apply to both stages; a name must be a specialisation point of at
    least one of them. Programs are cached per context (they die with it).
    """
    defines = dict(defines or {})
    key = (vertex, fragment, tuple(sorted((k, _token(v)) for k, v in defines.items())))
    cache_for_ctx = _PROGRAMS.setdefault(ctx, {})
    if key in cache_for_ctx:
        return cache_for_ctx[key]
    program = build_program(ctx, load_source(vertex), load_source(fragment), defines)
    cache_for_ctx[key] = program
    return program


def build_program(
    ctx: moderngl.Context,
    vs: ShaderSource,
    fs: ShaderSource,
    defines: Mapping[str, int | str] | None = None,
) -> moderngl.Program:
    """Specialise, compile and link two sources (uncached; ``get_program`` caches)."""
    defines = dict(defines or {})
    unknown = sorted(set(defines) - set(vs.defaults) - set(fs.defaults))
    if unknown:
        known = sorted(set(vs.defaults) | set(fs.defaults))
        raise ShaderError(
            f"{vs.name} + {fs.name} have no specialisation point {', '.join(unknown)}; "
            f"their #defines are {', '.join(known) or 'none'}"
        )
    vs_text = specialise(vs, {k: v for k, v in defines.items() if k in vs.defaults})
    fs_text = specialise(fs, {k: v for k, v in defines.items() if k in fs.defaults})
    try:
        program = ctx.program(vertex_shader=vs_text, fragment_shader=fs_text)
    except Exception as exc:
        raise ShaderError(_readable(str(exc), vs, fs, defines)) from None
    program.extra = {"name": f"{vs.name} + {fs.name}",
                     "uniforms": declared_uniforms(vs_text) | declared_uniforms(fs_text)}
    return program


def _readable(log: str, vs: ShaderSource, fs: ShaderSource, defines: Mapping) -> str:
    """A driver log with ``source:line(`` replaced by ``file:line(``."""
    parts = re.split(r"(?m)^(vertex_shader|fragment_shader)$", log)
    out, files = [], vs.files
    for part in parts:
        if part in ("vertex_shader", "fragment_shader"):
            files = vs.files if part == "vertex_shader" else fs.files
            out.append(part + ":")
            continue
        out.append(_MESSAGE_SOURCE.sub(lambda m, f=files: _where(f, int(m.group(2))) + "(", part))
    detail = " ".join(" ".join(out).split())
    return f"{vs.name} + {fs.name} with {dict(defines)} failed to build: {detail}"


def _where(files: tuple[str, ...], line: int) -> str:
    number, line = divmod(line, LINE_BLOCK)
    return f"{files[number] if number < len(files) else f'source {number}'}:{line}"


def declared_uniforms(text: str) -> frozenset[str]:
    """The names of every ``uniform`` declared in GLSL ``text``, in any ``#if`` branch."""
    return frozenset(_UNIFORM.findall(text))


def _active(prog, name: str) -> bool:
    """Whether ``prog`` has uniform ``name`` active; an error if its sources do not
    declare it (a misspelt name must not be silently dropped). A declared uniform the
    compiler optimised out (a variant that does not read it) is inactive."""
    if name in prog:
        return True
    extra = prog.extra if isinstance(prog.extra, dict) else {}
    if name not in extra.get("uniforms", ()):
        raise ShaderError(f"{extra.get('name', 'the program')} declares no uniform {name!r}")
    return False


def set_uniform(prog, name: str, value) -> None:
    """Set uniform ``name``; skipped when a variant does not read it (optimised out).

    Raises
    ------
    ShaderError : the program's sources do not declare ``name``.
    """
    if _active(prog, name):
        prog[name].value = value


def write_uniform(prog, name: str, data: bytes) -> None:
    """Write the raw bytes of uniform ``name`` (arrays, matrices), as :func:`set_uniform`."""
    if _active(prog, name):
        prog[name].write(data)
