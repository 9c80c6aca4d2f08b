"""The sweep's CSV and JSON are formatted a column at a time (report._column_text); the
bytes must be those of the csv module and of json.dumps cell by cell, NaN and inf included."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np

from cdm_cli.report.encode import sweep_csv_blocks, sweep_json_blocks


def columns(seed: int, size: int) -> dict:
    rng = np.random.default_rng(seed)
    values = rng.normal(size=size) * 10.0 ** rng.integers(-300, 300, size=size)
    values[rng.integers(0, size, size=size // 5)] = np.nan
    values[rng.integers(0, size, size=size // 10)] = np.inf
    values[rng.integers(0, size, size=size // 10)] = -np.inf
    values[rng.integers(0, size, size=3)] = -0.0
    return {
        "x": values,
        "ok": rng.random(size) > 0.5,
        "count": rng.integers(-5, 5, size=size),
        "tiny": np.full(size, 5e-324),
        "plain": np.linspace(0.0, 1.0, size),
    }


def reference_csv(blocks: list[dict]) -> str:
    """The csv module, one cell at a time: true/false, NaN and inf empty, numbers as str()."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(list(blocks[0]))
    for block in blocks:
        for row in zip(*(block[n].tolist() for n in block)):
            writer.writerow(
                [
                    "true"
                    if v is True
                    else "false"
                    if v is False
                    else ""
                    if isinstance(v, float) and not math.isfinite(v)
                    else v
                    for v in row
                ]
            )
    return buffer.getvalue()


def test_csv_blocks_are_the_csv_module_cell_by_cell():
    blocks = [columns(1, 500), columns(2, 37), columns(3, 1)]
    assert "".join(sweep_csv_blocks(blocks)) == reference_csv(blocks)


def test_json_blocks_are_json_dumps_of_the_rows():
    blocks = [columns(4, 200), columns(5, 3)]
    meta = {"gamma": [2.5, 2.0, 2.0, 2.0], "q_bound": 0.25, "tau_max": float("inf")}
    text = "".join(sweep_json_blocks(meta, blocks))
    rows = [
        {n: (None if isinstance(v, float) and not math.isfinite(v) else v) for n, v in zip(block, values)}
        for block in blocks
        for values in zip(*(block[n].tolist() for n in block))
    ]
    expected = json.dumps({**meta, "tau_max": None, "rows": rows}, indent=2, allow_nan=False) + "\n"
    assert text == expected
    assert json.loads(text)["rows"][0]["ok"] in (True, False)


def test_an_empty_sweep_still_has_its_header_and_an_empty_list():
    empty = {"q": np.array([]), "ok": np.array([], dtype=bool)}
    assert "".join(sweep_csv_blocks([empty])) == "q,ok\n"
    assert json.loads("".join(sweep_json_blocks({"gamma": [2.5]}, [empty])))["rows"] == []
