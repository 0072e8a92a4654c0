"""The CLI's number grammar (rif.numbers) and the memory budget (rif.limits)."""

import math

import pytest

from rif.limits import SizeLimitError, budget_bytes, check_bytes, format_bytes
from rif.numbers import NumberError, check_range, parse_integer, parse_number, parse_numbers

from tests.helpers import fresh_rng


@pytest.mark.parametrize("text", ["0", "-0", "+1", "12", "0.5", ".5", "5.", "-2.5e-3", "1E6", "+.25e+2"])
def test_plain_decimals_read_as_float_does(text):
    assert parse_number(text, "x") == float(text)


@pytest.mark.parametrize("text", ["", " 1", "1 ", "1_0", "\uff11", "\u0663", "1e", "e1", "--1", "0x10",
                                  "1.2.3", "inf", "-inf", "nan", "infinity", "1e400", ".", "+", "1,0"])
def test_anything_else_is_refused_with_the_value(text):
    with pytest.raises(NumberError, match="x must be"):
        parse_number(text, "x")


def test_random_floats_round_trip_and_ranges_hold():
    rng = fresh_rng("numbers")
    for x in rng.normal(0, 1e3, 200):
        assert parse_number(repr(float(x)), "x") == float(x)
        inside = -500 <= x <= 500
        try:
            parse_number(repr(float(x)), "x", -500, 500)
            assert inside
        except NumberError:
            assert not inside


def test_open_lower_bound_and_integers():
    with pytest.raises(NumberError, match=r"in \(0, 1\]"):
        parse_number("0", "t", 0.0, 1.0, lo_open=True)
    assert parse_number("1", "t", 0.0, 1.0, lo_open=True) == 1.0
    assert parse_integer("007", "n", 1, 10) == 7
    for bad in ("1.0", "1e2", "", "\uff17", "11"):
        with pytest.raises(NumberError):
            parse_integer(bad, "n", 1, 10)
    with pytest.raises(NumberError, match="must be a finite number"):
        check_range(math.nan, "v")


def test_comma_lists_count_and_each_value():
    assert parse_numbers("1,-2,3e1", "v", (2, 3)) == [1.0, -2.0, 30.0]
    with pytest.raises(NumberError, match="needs 2 or 3"):
        parse_numbers("1", "v", (2, 3))
    with pytest.raises(NumberError, match="'1,x': each value"):
        parse_numbers("1,x", "v", (2,))


def test_the_budget_and_its_message(monkeypatch):
    monkeypatch.setenv("RIF_MEMORY_LIMIT", str(2**20))
    assert budget_bytes() == 2**20
    check_bytes(2**20, "exactly the budget")
    with pytest.raises(SizeLimitError, match=r"grid would need 2 MiB of memory; at most 1 MiB"):
        check_bytes(2**21, "grid")
    with pytest.raises(SizeLimitError):
        check_bytes(math.inf, "an overflowing product")
    monkeypatch.delenv("RIF_MEMORY_LIMIT")
    assert 0 < budget_bytes()
    assert format_bytes(3.5 * 2**30) == "3.5 GiB" and format_bytes(12) == "12 bytes"
