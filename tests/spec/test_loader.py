"""The spec loader: YAML 1.2 core schema, plain data only, and its caps.

Reference: YAML 1.2.2, section 10.3.2 (core schema tag resolution). PyYAML's default
resolver follows YAML 1.1 instead, where `010` is 8, `1:30` is 90 and `on` is true.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cdm_cli.errors import SpecError
from cdm_cli.io import files
from cdm_cli.spec import MAX_DEPTH, MAX_SPEC_BYTES, MAX_VALUES, load_design_spec, parse_yaml, read_text

CORE_SCHEMA = [
    # (plain scalar, value under the YAML 1.2 core schema); the YAML 1.1 reading in the comment
    ("010", 10),  # 8
    ("0o17", 15),  # string
    ("0x1F", 31),
    ("-12", -12),
    ("+12", 12),
    ("1:30", "1:30"),  # 90
    ("on", "on"),  # True
    ("yes", "yes"),  # True
    ("off", "off"),  # False
    ("1_000", "1_000"),  # 1000
    ("2001-12-14", "2001-12-14"),  # a date
    ("0b101", "0b101"),  # 5
    ("true", True),
    ("False", False),
    ("TRUE", True),
    ("~", None),
    ("null", None),
    ("", None),
    ("1e-3", 1e-3),  # a string in PyYAML
    ("4.016E+2", 401.6),
    ("-.5e+2", -50.0),
    ("1.", 1.0),
    (".5", 0.5),
    (".inf", math.inf),
    ("-.Inf", -math.inf),
    ("1e", "1e"),
    ("0x1F.8", "0x1F.8"),
    ("=", "="),  # the YAML 1.1 value key
    ("<<", "<<"),  # the YAML 1.1 merge key
]


@pytest.mark.parametrize("text, value", CORE_SCHEMA)
def test_plain_scalars_resolve_by_the_yaml_1_2_core_schema(text, value):
    data, _ = parse_yaml(f"v: {text}\n", "t.yaml")
    assert data["v"] == value and type(data["v"]) is type(value)


def test_nan_is_a_float():
    data, _ = parse_yaml("v: .NaN\n", "t.yaml")
    assert math.isnan(data["v"])


def test_quoted_and_explicit_strings_stay_strings():
    data, _ = parse_yaml("a: '010'\nb: \"true\"\nc: !!str 12\nd: !!float 1\ne: !!int 0x10\n", "t.yaml")
    assert data == {"a": "010", "b": "true", "c": "12", "d": 1.0, "e": 16}
    assert type(data["d"]) is float


def test_a_leading_zero_is_decimal_in_a_physical_spec(tmp_path):
    path = tmp_path / "drive.yaml"
    path.write_text("plant:\n  Jm: 010\n  Jl: 0x10\n  Ks: 0o17\n")
    plant = load_design_spec(path).plant
    assert (plant.Jm, plant.Jl, plant.Ks) == (10.0, 16.0, 15.0)


@pytest.mark.parametrize(
    "text, words",
    [
        ("q: !!float nope", "t.yaml:1:4: 'nope' is not a valid !!float"),
        ("q: !!int 0.6", "t.yaml:1:4: '0.6' is not a valid !!int"),
        ("q: !!int 010.5", "not a valid !!int"),
        ("q: !!bool on", "t.yaml:1:4: 'on' is not a valid !!bool"),
        ("q: !!null 0", "'0' is not a valid !!null"),
        ("q: !!timestamp 2001-12-14", "the tag '!!timestamp' is not allowed"),
        ("q: !!python/tuple [1, 2]", "the tag '!!python/tuple' is not allowed"),
        ("q: !!omap [a: 1]", "the tag '!!omap' is not allowed"),
        ("q: !custom {a: 1}", "the tag '!custom' is not allowed"),
        ('q: "\\ud83d"', "lone surrogate U+D83D"),
        ('q: "\\0"', "control character U+0000"),
    ],
)
def test_mismatched_and_foreign_tags_are_located_spec_errors(text, words):
    with pytest.raises(SpecError) as info:
        parse_yaml(text + "\n", "t.yaml")
    assert words in str(info.value) and str(info.value).startswith("t.yaml:1:")


def test_a_surrogate_pair_written_as_one_escape_is_fine():
    data, _ = parse_yaml('name: "drive \\U0001F600"\n', "t.yaml")
    assert data["name"] == "drive \U0001f600"


TAGS = [
    "",
    "!!str ",
    "!!int ",
    "!!float ",
    "!!bool ",
    "!!null ",
    "!!binary ",
    "!!timestamp ",
    "!!python/object:os.system ",
    "!!python/name:os.system ",
    "!!python/object/apply:os.system ",
    "!local ",
    "!!set ",
    "!!map ",
    "!!seq ",
]


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(TAGS), st.text(max_size=20), st.sampled_from(["{}", "[]", "'{}'", "{} ", "[{}]", "{{a: {}}}"]))
def test_no_tag_builds_anything_but_plain_data(tag, text, shape):
    """Whatever the tag and value, the loader gives str/int/float/bool/None/list/dict, or a SpecError."""
    document = "v: " + shape.format(tag + text.replace("\n", " ")) + "\n"

    def plain(value):
        if isinstance(value, dict):
            return all(isinstance(k, str) and plain(v) for k, v in value.items())
        if isinstance(value, list):
            return all(plain(v) for v in value)
        return value is None or type(value) in (str, int, float, bool)

    try:
        data, _ = parse_yaml(document, "t.yaml")
    except SpecError as exc:
        assert str(exc)  # refused, with a message
    else:
        assert plain(data)


# -- caps -----------------------------------------------------------------------------------
def test_values_up_to_the_cap_are_read_and_one_more_is_refused():
    within = "v: [" + ",".join(["1"] * (MAX_VALUES - 3)) + "]\n"  # + the mapping, its key and the list
    assert len(parse_yaml(within, "t.yaml")[0]["v"]) == MAX_VALUES - 3
    with pytest.raises(SpecError, match=f"more than {MAX_VALUES} values"):
        parse_yaml("v: [" + ",".join(["1"] * (MAX_VALUES - 2)) + "]\n", "t.yaml")


def test_aliases_count_once_per_use():
    """Ten aliases of a 1000-value list are 10000 values, as the models would see them."""
    text = "a: &a [" + ",".join(["1"] * 999) + "]\nb: [" + ",".join(["*a"] * 10) + "]\n"
    with pytest.raises(SpecError, match="the aliases expand to more than"):
        parse_yaml(text, "t.yaml")
    data, _ = parse_yaml("a: &a [1, 2]\nb: *a\nc: *a\n", "t.yaml")
    assert data == {"a": [1, 2], "b": [1, 2], "c": [1, 2]}


def test_nesting_up_to_the_cap_is_read_and_deeper_is_refused():
    depth = MAX_DEPTH - 1  # lists below the top-level mapping: MAX_DEPTH levels in all
    data, _ = parse_yaml("v: " + "[" * depth + "1" + "]" * depth + "\n", "t.yaml")
    for _ in range(depth + 1):
        data = data["v"] if isinstance(data, dict) else data[0]
    assert data == 1
    with pytest.raises(SpecError, match=f"t.yaml:1:{4 + depth}: nested deeper than {MAX_DEPTH} levels"):
        parse_yaml("v: " + "[" * (depth + 1) + "1" + "]" * (depth + 1) + "\n", "t.yaml")


def test_a_deep_chain_of_aliases_is_refused_without_a_recursion_error():
    lines = ["a0: &a0 [1]"] + [f"a{i}: &a{i} [*a{i - 1}]" for i in range(1, 200)]
    with pytest.raises(SpecError, match="nested deeper than"):
        parse_yaml("\n".join(lines) + "\n", "t.yaml")


@pytest.mark.parametrize("digits, refused", [(308, False), (309, True), (400, True), (401, True)])
def test_integers_must_fit_in_a_double(digits, refused):
    text = f"v: {'9' * digits}\n"
    if refused:
        with pytest.raises(SpecError, match="t.yaml:1:4: "):
            parse_yaml(text, "t.yaml")
    else:
        assert parse_yaml(text, "t.yaml")[0]["v"] == int("9" * digits)


def test_a_spec_of_exactly_the_cap_is_read_and_one_byte_more_is_refused(tmp_path):
    head = b"name: x\n"
    path = tmp_path / "s.yaml"
    path.write_bytes(head + b"#" * (MAX_SPEC_BYTES - len(head) - 1) + b"\n")
    assert read_text(path).startswith("name: x")
    path.write_bytes(head + b"#" * (MAX_SPEC_BYTES - len(head)) + b"\n")
    with pytest.raises(SpecError, match=f"is {MAX_SPEC_BYTES + 1} bytes; a spec may be at most"):
        read_text(path)


def test_a_file_that_reports_size_zero_is_still_capped(monkeypatch, tmp_path):
    """Files such as those in /proc report st_size 0: the read itself stops at the cap."""
    path = tmp_path / "s.yaml"
    path.write_bytes(b"#" * (MAX_SPEC_BYTES + 10))
    real_stat = os.stat

    class Zero:
        def __init__(self, status):
            self.st_mode, self.st_size = status.st_mode, 0

    monkeypatch.setattr(files.os, "stat", lambda p, *a, **k: Zero(real_stat(p, *a, **k)))
    with pytest.raises(SpecError, match="larger than 1048576 bytes"):
        read_text(path)


def test_special_files_are_refused_before_they_are_opened(tmp_path):
    fifo = tmp_path / "spec.fifo"
    os.mkfifo(fifo)
    for path in (fifo, Path("/dev/zero"), Path("/dev/null")):
        with pytest.raises(SpecError, match=f"^{path}: is not a regular file"):
            read_text(path)


# -- YAML 1.2 line breaks: LF and CR only (YAML 1.2.2, section 5.4) ------------------------------
@pytest.mark.parametrize("character", ["\u2028", "\u2029"])
def test_unicode_separators_are_characters_of_the_text(character):
    """Where YAML 1.1 (and PyYAML) break the line, YAML 1.2 keeps the character in the value, and the
    line count goes on at LF only; the escapes \\L and \\P of double-quoted text still give them."""
    from cdm_cli.spec.loader import parse_yaml

    data, marks = parse_yaml(f"a: x{character}y\nb: 'p{character}q'\nc: \"\\L\\P\"\nd: [{character}z]\n", "t.yaml")
    assert data == {"a": f"x{character}y", "b": f"p{character}q", "c": "\u2028\u2029", "d": [f"{character}z"]}
    assert marks[("d",)] == (4, 4)


def test_escapes_that_give_lone_surrogates_are_still_refused_beside_separators():
    """The scanner reads U+2028 as a stand-in (a lone surrogate); an escaped surrogate in the same
    value is not taken for one."""
    from cdm_cli.spec.loader import parse_yaml

    with pytest.raises(SpecError, match=r"t.yaml:1:4: the text holds a lone surrogate U\+D801"):
        parse_yaml('a: "\u2028\\ud801"\n', "t.yaml")
    with pytest.raises(SpecError, match=r"t.yaml:1:4: the text holds a lone surrogate U\+D800"):
        parse_yaml('a: "\\ud800"\n', "t.yaml")
