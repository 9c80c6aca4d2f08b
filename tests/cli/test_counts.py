"""Counts the user controls are bounded before anything is allocated, and each cap is in the help."""

from __future__ import annotations

import tracemalloc

import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app

runner = CliRunner()
HUGE = [
    (["gamma1-search", "--orders", "4-1000000000"], "orders must lie between 2 and 30"),
    (["responses", "--orders", "2-99999999999999999999"], "orders must lie between 2 and 30"),
    (["responses", "--orders", ",".join(["4"] * 100_000)], "orders must lie between 2 and 30"),
    (["responses", "--orders", "4,4"], "an order is given twice"),
    (["responses", "--orders", "10-4"], "orders must lie between 2 and 30"),
    (["gamma1-search", "--orders", "31"], "orders must lie between 2 and 30"),
    (["sensitivity", "--gamma", ",".join(["2"] * 499)], "499 ratios: at most 29 (order 30)"),
    (["sensitivity", "--gamma", ",".join(["2"] * 1_000_000)], "1000000 ratios: at most 29 (order 30)"),
    (["target", "--gamma", ",".join(["2"] * 30), "--tau", "1"], "30 ratios: at most 29 (order 30)"),
    (["sweep-q", "--gamma", ",".join(["2"] * 100_000)], "100000 ratios: at most 29"),
    (["analyze", *["1"] * 32], "32 coefficients: at most 31 (degree 30)"),
    (["diagram", *["1"] * 500, "--plot", "{tmp}/cd.png"], "500 coefficients: at most 31 (degree 30)"),
]


@pytest.mark.parametrize("args, words", HUGE, ids=[" ".join(a)[:40] for a, _ in HUGE])
def test_a_huge_count_is_refused_before_allocating(tmp_path, args, words):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    tracemalloc.start()
    try:
        result = runner.invoke(app, args)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert result.exit_code == 2
    assert words in result.output
    # The argument strings themselves are there already; a list of 10^9 orders would be gigabytes.
    assert peak < 64 << 20
    assert list(tmp_path.iterdir()) == []


def test_the_largest_counts_are_accepted():
    result = runner.invoke(app, ["responses", "--orders", "29,30", "-f", "json"])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["analyze", *["1"] * 31, "-f", "json"])
    assert result.exit_code in (0, 1), result.output


@pytest.mark.parametrize(
    "command, words",
    [
        ("gamma1-search", "orders 3 to 30"),
        ("responses", "orders 2 to 30"),
        ("sensitivity", "at most 29 (order 30)"),
        ("target", "at most 29 (order 30)"),
        ("analyze", "3 to 31 (degree 2 to 30)"),
        ("diagram", "at most 31 (degree 30)"),
    ],
)
def test_each_cap_is_stated_in_the_help(command, words):
    result = runner.invoke(app, [command, "--help"], terminal_width=200)
    assert result.exit_code == 0
    assert words in " ".join(result.output.split())
