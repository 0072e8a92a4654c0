"""The CLI's error lines: argparse in one line with the --help pointer, values joined to
their option, numeric warnings as one line (app.cli)."""

import argparse
import warnings

import numpy as np
import pytest

from app.cli import _run, build_parser, join_values, main


@pytest.mark.parametrize("argv,expect", [
    (["relight", "f.exr", "--light"], "argument --light: expected one argument (see rif relight --help)"),
    (["synth", "lambert-sphere", "-o", "x.exr", "--resolution", "-5x3"], "--resolution must look like"),
    (["relight", "f.exr", "--light", "-inf,0", "-o", "x.png"], None),
    (["bound", "--brdf", "lambert", "--zmin", "1e-300"], "argument --zmin: the value must be in [1e-06, 1e+06]"),
    (["depth", "f.exr", "-o", "d.exr", "--subdivide", "\uff13"], "argument --subdivide: the value must be a whole"),
    (["nonsense"], "argument COMMAND: invalid choice"),
])
def test_usage_errors_are_one_line(argv, expect, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rif"), err
    if expect:
        assert expect in err, err


def test_values_that_start_with_a_minus_are_joined_to_their_option():
    parser = build_parser()
    argv = ["relight", "f.exr", "--light", "-0.5,0", "--light", "-inf,0", "-o", "-x.png", "--json"]
    assert join_values(parser, argv) == ["relight", "f.exr", "--light=-0.5,0", "--light=-inf,0",
                                         "-o=-x.png", "--json"]
    # an option string stays an option, and flags take no value
    assert join_values(parser, ["relight", "--light", "--json"]) == ["relight", "--light", "--json"]
    assert join_values(parser, ["info", "--json", "-5"]) == ["info", "--json", "-5"]


def test_a_numeric_warning_becomes_one_line(capsys):
    def noisy(args):
        np.log(np.zeros(1))  # divide by zero: a RuntimeWarning
        return 0

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        assert _run(argparse.Namespace(func=noisy, command="x")) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "rif x: warning: a numeric problem (divide by zero" in err
