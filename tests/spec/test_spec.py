"""Spec loading: every bad spec in tests/data/bad gives one clear SpecError; specs/ validate."""

import json
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from cdm_cli.errors import SpecError
from cdm_cli.spec import DesignSpec, design_schema, load_design_spec, parse_yaml, validate

DATA = Path(__file__).resolve().parents[1] / "data"
ROOT = Path(__file__).resolve().parents[2]

# file -> (line or None, text the message must contain)
BAD_SPECS = {
    "a-directory": (None, "is a directory"),
    "binary.yaml": (None, "binary file"),
    "not-utf8.yaml": (None, "not UTF-8"),
    "empty.yaml": (None, "the file is empty"),
    "syntax-error.yaml": (3, "YAML syntax error"),
    "not-a-mapping.yaml": (1, "must be a mapping"),
    "non-string-key.yaml": (1, "keys must be names"),
    "wrong-type-string.yaml": (2, "plant.Jm: expected a number, got 'heavy'"),
    "wrong-type-quoted-number.yaml": (2, "plant.Jm: expected a number"),
    "wrong-type-bool.yaml": (2, "plant.Jm: expected a number, got True"),
    "wrong-type-plant-list.yaml": (1, "plant: expected a mapping (key: value), got a list"),
    "wrong-type-gamma-scalar.yaml": (3, "gamma: expected a list, got 2.5"),
    "missing-plant.yaml": (1, "plant: required field is missing"),
    "missing-ks.yaml": (2, "plant: missing Ks"),
    "missing-rise-time.yaml": (4, "target.rise_time: required field is missing"),
    "unknown-key-kss.yaml": (4, "plant.Kss: unknown key 'Kss'; did you mean 'Ks'?"),
    "unknown-key-gama.yaml": (3, "did you mean 'gamma'?"),
    "unknown-key-requirement.yaml": (4, "did you mean 'phase_margin_min_deg'?"),
    "duplicate-key.yaml": (5, "plant.Jm: duplicate key 'Jm' (first given on line 2)"),
    "duplicate-top-key.yaml": (3, "duplicate key 'plant'"),
    "zero-jm.yaml": (2, "plant.Jm: must be above 0, got 0"),
    "negative-jl.yaml": (3, "plant.Jl: must be above 0, got -0.0024"),
    "nan-ks.yaml": (4, "plant.Ks: expected a finite number, got nan"),
    "infinite-jm.yaml": (2, "plant.Jm: expected a finite number, got inf"),
    "q-above-one.yaml": (2, "plant.q: must be below 1, got 1.2"),
    "q-zero.yaml": (2, "plant.q: must be above 0, got 0"),
    "both-plant-forms.yaml": (2, "not both"),
    "gamma-too-short.yaml": (3, "takes 4 ratios gamma_1, gamma_2, gamma_3, gamma_4, got 3"),
    "gamma-too-long.yaml": (3, "takes 4 ratios gamma_1, gamma_2, gamma_3, gamma_4, got 5"),
    "gamma-zero-entry.yaml": (3, "gamma[1]: must be above 0, got 0"),
    "gamma-negative-entry.yaml": (3, "gamma[2]: must be above 0, got -2"),
    "rise-time-negative.yaml": (4, "target.rise_time: must be above 0, got -0.1"),
    "target-output-unknown.yaml": (5, "target.output: expected one of 'load' or 'drive', got 'torque'"),
    "requirement-negative.yaml": (4, "requirements.overshoot_max_pct: must be at least 0, got -1"),
    "ip-gamma-wrong-length.yaml": (4, "gamma: the ip controller takes 2 ratios gamma_1, gamma_2, got 3"),
    "free-ratio-on-ipd.yaml": (4, "free: free ratios apply to the m-ipd controller only"),
    "controller-unknown.yaml": (3, "controller: expected one of 'm-ipd', 'i-pd' or 'ip', got 'pid'"),
}


def test_the_corpus_and_the_table_list_the_same_files():
    on_disk = {p.name for p in (DATA / "bad").iterdir()}
    assert on_disk == set(BAD_SPECS)


@pytest.mark.parametrize("name", sorted(BAD_SPECS))
def test_bad_spec_gives_a_located_message(name):
    line, text = BAD_SPECS[name]
    path = DATA / "bad" / name
    with pytest.raises(SpecError) as info:
        load_design_spec(path)
    message = str(info.value)
    assert text in message
    assert message.startswith(str(path))
    if line is not None:
        assert message.startswith(f"{path}:{line}:")


def test_missing_file():
    with pytest.raises(SpecError, match="no such file"):
        load_design_spec(DATA / "bad" / "does-not-exist.yaml")


def test_exponent_floats_are_numbers_as_in_yaml_1_2():
    data, _ = parse_yaml("Jm: 4.016e-3\nJl: 1E5\nKs: -.5e+2\nname: 1e\n", "t.yaml")
    assert data == {"Jm": 4.016e-3, "Jl": 1e5, "Ks": -50.0, "name": "1e"}


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_loader_raises_only_spec_errors_on_any_text(text):
    try:
        data, marks = parse_yaml(text, "fuzz.yaml")
        validate(data, marks, DesignSpec, "fuzz.yaml")
    except SpecError:
        pass


yaml_values = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=12,
)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(["plant", "gamma", "target", "requirements", "name", "Jm"]), yaml_values))
def test_loader_raises_only_spec_errors_on_any_structure(data):
    text = yaml.safe_dump(data)
    try:
        spec = validate(*parse_yaml(text, "fuzz.yaml"), DesignSpec, "fuzz.yaml")
    except SpecError as exc:
        assert str(exc) and "Input should" not in str(exc)  # refused, in our words
    else:
        assert isinstance(spec, DesignSpec)


def test_every_example_spec_validates_against_its_schema_and_carries_the_modeline():
    """Each spec names its schema in the modeline: the design schema or the loop schema."""
    import jsonschema

    from cdm_cli.spec import LoopSpec, load_loop_spec

    kinds = {
        "cdm-spec.schema.json": (design_schema(), load_design_spec),
        "cdm-loop.schema.json": (design_schema(LoopSpec), load_loop_spec),
    }
    specs = sorted((ROOT / "specs").glob("*.yaml"))
    assert len(specs) >= 8
    seen = set()
    for path in specs:
        text = path.read_text()
        first = text.splitlines()[0]
        assert first.startswith("# yaml-language-server: $schema="), path
        name = first.split("=", 1)[1]
        schema, loader = kinds[name]
        seen.add(name)
        jsonschema.Draft7Validator.check_schema(schema)
        data, _ = parse_yaml(text, str(path))
        errors = list(jsonschema.Draft7Validator(schema).iter_errors(data))
        assert not errors, (path, errors)
        loader(path)
    assert seen == set(kinds)


def test_schema_rejects_what_the_loader_rejects():
    import jsonschema

    validator = jsonschema.Draft7Validator(design_schema())
    for name in ["unknown-key-kss.yaml", "zero-jm.yaml", "wrong-type-string.yaml", "missing-plant.yaml"]:
        data, _ = parse_yaml((DATA / "bad" / name).read_text(), name)
        assert list(validator.iter_errors(data)), name


def test_committed_schema_files_are_current():
    from cdm_cli.spec import LoopSpec

    assert json.loads((ROOT / "specs" / "cdm-spec.schema.json").read_text()) == design_schema()
    assert json.loads((ROOT / "specs" / "cdm-loop.schema.json").read_text()) == design_schema(LoopSpec)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(["plant", "controller", "gamma", "tau", "num", "Ac"]), yaml_values))
def test_loop_loader_raises_only_spec_errors_on_any_structure(data):
    from cdm_cli.spec import LoopSpec

    try:
        validate(*parse_yaml(yaml.safe_dump(data), "fuzz.yaml"), LoopSpec, "fuzz.yaml")
    except SpecError as exc:
        assert str(exc) and "Input should" not in str(exc)  # refused, in our words
