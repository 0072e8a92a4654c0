"""The ``rif`` command line: ``main(argv=None) -> int``.

Exit codes: 0 ok, 1 runtime failure, 2 bad input or usage. Each subcommand lives in
``app/commands/<name>.py`` with ``register(subparsers)``; headless commands never
import glfw or imgui.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings

from rif.errors import InputError

# Subcommand modules, in the order --help lists them, with their one-line help. Only the
# command being run is imported (``rif --help`` imports none: start-up stays short).
COMMANDS = {
    "demo": "synthesise, relight and check a scene end to end",
    "synth": "render a scene's field",
    "compress": "compress a field with a certified added error",
    "truth": "render a scene exactly under lights",
    "relight": "relight a field (or a .ptm/.rti/relight file) under novel lights",
    "export": "write a field as .ptm, .rti or a relight folder",
    "info": "describe a field file",
    "compare": "greylevel error between two EXR images",
    "bound": "sampling bounds: B2, light spacing, depth error, depth layers",
    "depth": "recover depth for a field by a layer search",
    "view": "interactive viewer: drag lights over the relit image",
    "bench": "benchmarks: GL vs NumPy vs the memory floor",
    "experiment": "reproduce the paper's experiments (Figs. 4, 10, 11)",
    "simulate": "photograph a preset as a capture folder",
    "import": "import a capture (photos + light file) as a field",
    "plan": "plan a capture: light positions for a tolerance or a budget",
}

MODULES = {"import": "import_capture"}  # commands whose module name differs (import is a keyword)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # usage errors: one line and the --help pointer, exit 2
        raise SystemExit(f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)")


def _chosen(argv: list[str] | None) -> str | None:
    """The subcommand named in ``argv`` (the first word that is not an option)."""
    for token in argv or ():
        if not token.startswith("-"):
            return token if token in COMMANDS else None
    return None


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; only the command named in ``argv`` is imported and fully registered
    (``argv=None``: every command, e.g. for documentation)."""
    parser = _Parser(
        prog="rif",
        description="Relighting with the reflected irradiance field (Lin et al., IJCV 2002).",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    subparsers.required = True
    chosen = _chosen(argv)
    for name, text in COMMANDS.items():
        if argv is not None and name != chosen:
            subparsers.add_parser(name, help=text)
            continue
        try:
            module = importlib.import_module(f"app.commands.{MODULES.get(name, name)}")
        except ModuleNotFoundError as exc:
            if exc.name != f"app.commands.{MODULES.get(name, name)}":
                raise
            continue  # not built yet
        module.register(subparsers)
    return parser


def _value_options(parser: argparse.ArgumentParser, argv: list[str]) -> tuple[set, set]:
    """The option strings of the subcommand in ``argv`` that take one value, and all of them."""
    sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    command = next((t for t in argv if not t.startswith("-")), None)
    chosen = sub.choices.get(command) if sub is not None and command else None
    actions = (chosen or parser)._option_string_actions
    takes = {s for s, a in actions.items() if a.nargs is None and not isinstance(
        a, argparse._StoreConstAction | argparse._StoreTrueAction | argparse._StoreFalseAction
        | argparse._CountAction | argparse._HelpAction | argparse._VersionAction)}
    return takes, set(actions)


def join_values(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """Join a value that starts with ``-`` to its option (``--light -0.5,0`` ->
    ``--light=-0.5,0``): argparse would take it for an option, and a bad value such as
    ``-5x3`` or ``-inf,0`` must be reported against the option it was given to."""
    takes, known = _value_options(parser, argv)
    out: list[str] = []
    it = iter(argv)
    for token in it:
        if token in takes:
            value = next(it, None)
            if value is not None and value.startswith("-") and value not in known and value != "--":
                out.append(f"{token}={value}")
                continue
            out.append(token)
            if value is not None:
                out.append(value)
            continue
        out.append(token)
    return out


def _run(args: argparse.Namespace) -> int:
    """Run the command; a numeric RuntimeWarning is reported on one line, not as a warning block."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        code = int(args.func(args) or 0)
    numeric = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    for w in caught:
        if w not in numeric:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    if numeric and code == 0:
        print(f"rif {args.command}: warning: a numeric problem ({_one_line(numeric[0].message)}); "
              "the result may be inaccurate", file=sys.stderr)
    return code


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    argv = join_values(parser, argv)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
            return 2
        return int(exc.code or 0)
    try:
        return _run(args)
    except (InputError, FileNotFoundError, IsADirectoryError, NotADirectoryError,
            PermissionError) as exc:
        print(f"rif {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `rif info ... | head`: the reader left, nothing is wrong
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"rif {args.command}: interrupted", file=sys.stderr)
        return 1
    except Exception as exc:  # a runtime failure still gets one line, not a traceback
        if os.environ.get("RIF_DEBUG"):
            raise
        print(f"rif {args.command}: failed: {type(exc).__name__}: {_one_line(exc)} "
              "(set RIF_DEBUG=1 for a traceback)", file=sys.stderr)
        return 1


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename:
        return f"{exc.strerror or exc}: {exc.filename}"
    return " ".join(str(exc).split())


if __name__ == "__main__":
    sys.exit(main())
