"""The layers of pyproject.toml's import contract hold for the imports under `if TYPE_CHECKING:` too.

lint-imports leaves those imports out (`exclude_type_checking_imports`, one option for every
contract: the others let report/ and cli/ name the types they format and pass on). A type
named from a higher layer still ties the lower one to it, so the layers are checked here on
the graph with them, from the contract's own list of layers.
"""

from __future__ import annotations

from pathlib import Path

import grimp
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parents[1]


def _layers(package: str = "cdm_cli") -> list[grimp.Layer]:
    """The layers contract of pyproject.toml as grimp's layers (of `package` in place of cdm_cli):
    `a : b` siblings that may import each other, `a | b` independent ones."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    (contract,) = [c for c in config["contracts"] if c["type"] == "layers"]
    layers = []
    for layer in contract["layers"]:
        independent = "|" in layer
        names = [package + name.strip().removeprefix("cdm_cli") for name in layer.replace("|", ":").split(":")]
        layers.append(grimp.Layer(*names, independent=independent))
    return layers


def test_no_import_points_up_a_layer_even_for_types_only():
    graph = grimp.build_graph("cdm_cli", exclude_type_checking_imports=False)
    illegal = graph.find_illegal_dependencies_for_layers(layers=_layers())
    found = sorted(
        f"{dependency.importer} -> {dependency.imported}: "
        + "; ".join(
            " -> ".join([", ".join(sorted(route.heads)), *route.middle, ", ".join(sorted(route.tails))])
            for route in dependency.routes
        )
        for dependency in illegal
    )
    assert not found


def test_the_check_sees_an_upward_import_for_types_only(tmp_path, monkeypatch):
    """A package laid out as the contract's rooms, whose report/ names a type of api/ under
    TYPE_CHECKING only: the same check finds it."""
    package = tmp_path / "layered"
    for room in ("cli", "api", "spec", "report", "plots", "io", "reproduction", "core"):
        (package / room).mkdir(parents=True)
        (package / room / "__init__.py").write_text("")
    for module in ("__init__", "errors", "numerals", "limits"):
        (package / f"{module}.py").write_text("")
    (package / "api" / "drive.py").write_text("class Verdict: ...\n")
    (package / "report" / "serialize.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..api.drive import Verdict\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    graph = grimp.build_graph("layered", exclude_type_checking_imports=False, cache_dir=None)
    illegal = graph.find_illegal_dependencies_for_layers(layers=_layers("layered"))
    assert {(d.importer, d.imported) for d in illegal} == {("layered.report", "layered.api")}
