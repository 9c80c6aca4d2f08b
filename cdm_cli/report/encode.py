"""Encoders: plain data -> JSON, CSV and Markdown text, and the text of a table cell.

One rule for NaN and +-inf (undefined or unbounded) in every encoder: null in JSON, an empty
cell in CSV, and "—" (NOT_A_NUMBER) in tables and Markdown.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable, Iterable, Iterator
from typing import Any


def json_number(value: float | None) -> float | None:
    """JSON has no inf or NaN: both become null (documented as 'unbounded / undefined')."""
    if value is None or not math.isfinite(value):
        return None
    return float(value)


def json_safe(data: Any) -> Any:
    """NaN and inf become None (JSON null: undefined or unbounded), everywhere in the structure."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: json_safe(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [json_safe(v) for v in data]
    return data


def to_json(data: Any) -> str:
    return json.dumps(json_safe(data), indent=2, allow_nan=False) + "\n"


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    """Nested mappings -> dotted keys; a list stays one value (one CSV cell, JSON-encoded)."""
    flat: dict[str, Any] = {}
    if isinstance(data, dict):
        for key, value in data.items():
            flat.update(_flatten(value, f"{prefix}.{key}" if prefix else str(key)))
    else:
        flat[prefix] = data
    return flat


def csv_cell(value: Any) -> Any:
    """A CSV cell: true/false, lists as JSON (null inside), NaN, inf and None as an empty cell, text
    on one line (one_line)."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(json_safe(value), allow_nan=False)
    if isinstance(value, str):  # csv quotes LF only: a CR, U+2028 or ESC would reach the reader raw
        return one_line(value)
    return value


def to_csv_rows(rows: list[dict[str, Any]]) -> str:
    """CSV with one header line; nested keys are joined with dots (`gains.physical.Kp`), lists JSON-encoded."""
    flat = [_flatten(r) for r in rows]
    header: list[str] = []
    seen: set[str] = set()
    for row in flat:
        for key in row:
            if key not in seen:
                seen.add(key)
                header.append(key)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=header, lineterminator="\n")
    writer.writeheader()
    for row in flat:
        writer.writerow({k: csv_cell(v) for k, v in row.items()})
    return buffer.getvalue()


def sweep_to_json(meta: dict[str, Any], columns: dict[str, Any], tail: dict[str, Any] | None = None) -> str:
    """{..meta.., "rows": [{column: value}], ..tail..}; NaN and inf become null."""
    return "".join(sweep_json_blocks(meta, [columns], None if tail is None else lambda: tail))


def _column_text(values: Any, missing: str) -> list[str] | None:
    """The cells of one numeric or boolean column as text, as json and csv write them
    (floats by repr, booleans true/false), non-finite values as `missing`; None for any other
    column. A column at a time, not a cell at a time: a million-row sweep has 20 million cells."""
    import numpy as np

    values = np.asarray(values)
    if values.dtype == bool:
        return np.where(values, "true", "false").tolist()
    if values.dtype.kind in "iu":
        return [str(v) for v in values.tolist()]
    if values.dtype.kind != "f":
        return None
    finite = np.isfinite(values)
    cells = list(map(repr, values.tolist()))
    if not finite.all():
        for i in np.nonzero(~finite)[0].tolist():
            cells[i] = missing
    return cells


_TEXT_ROWS = 4_096  # rows formatted at a time: their cells are Python strings, 50 bytes each


def _row_slices(blocks: Iterable[dict[str, Any]]) -> Iterator[dict[str, Any]]:
    """The blocks of columns cut into pieces of at most _TEXT_ROWS rows (at least one piece per block)."""
    import numpy as np

    for columns in blocks:
        size = len(next(iter(columns.values()))) if columns else 0
        for start in range(0, max(size, 1), _TEXT_ROWS):
            yield {n: np.asarray(v)[start : start + _TEXT_ROWS] for n, v in columns.items()}


def sweep_json_blocks(
    meta: dict[str, Any], blocks: Iterable[dict[str, Any]], after: Callable[[], dict[str, Any]] | None = None
) -> Iterator[str]:
    """sweep_to_json of the concatenated blocks of columns, as text one block at a time
    (the same bytes): a long sweep is written as it is computed, never held whole. after() gives
    the fields after the rows, once every block has passed."""
    import numpy as np

    meta = {k: json_number(v) if isinstance(v, float) else v for k, v in meta.items()}
    head, tail = to_json({**meta, "rows": [0]}).rsplit("0", 1)
    yield head.rstrip(" ").rstrip("\n")
    first = True
    for columns in _row_slices(blocks):
        names = list(columns)
        cells = [_column_text(columns[n], "null") for n in names]
        if any(c is None for c in cells):  # a column of other values: json.dumps row by row
            lists = [np.asarray(columns[n]).tolist() for n in names]
            rows = [
                json.dumps(json_safe(dict(zip(names, values))), indent=2, allow_nan=False).replace("\n", "\n    ")
                for values in zip(*lists)
            ]
        else:  # the layout of json.dumps(row, indent=2), indented by four
            keys = [json.dumps(n) + ": " for n in names]
            rows = [
                "{\n      " + ",\n      ".join(map(str.__add__, keys, values)) + "\n    }" for values in zip(*cells)
            ]
        if rows:
            yield ("\n    " if first else ",\n    ") + ",\n    ".join(rows)
            first = False
    if after is not None:  # the fields after the rows, laid out as to_json lays out the whole
        fields = to_json({"rows": [], **after()})
        tail = tail.split("]", 1)[0] + "]," + fields.split("],", 1)[1]
    yield tail if not first else "]" + tail.split("]", 1)[1]


def sweep_to_csv(columns: dict[str, Any]) -> str:
    """One header line, one row per point; NaN and inf (an unbounded gain margin) are empty cells."""
    return "".join(sweep_csv_blocks([columns]))


def sweep_csv_blocks(blocks: Iterable[dict[str, Any]]) -> Iterator[str]:
    """sweep_to_csv of the concatenated blocks of columns, one block of text at a time."""
    import numpy as np

    header = True
    for columns in _row_slices(blocks):
        names = list(columns)
        cells = [_column_text(columns[n], "") for n in names]
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        if header:
            writer.writerow(names)
            header = False
        if any(c is None for c in cells):  # a column of other values: the csv module, cell by cell
            lists = [np.asarray(columns[n]).tolist() for n in names]
            writer.writerows([csv_cell(v) for v in values] for values in zip(*lists))
        elif cells and cells[0]:  # numbers and booleans need no quoting
            buffer.write("\n".join(map(",".join, zip(*cells))) + "\n")
        yield buffer.getvalue()


# -- text from the user (file names, spec names) inside written files -------------------
def _escape(char: str) -> str:
    """A character that is not printable as an escape: a lone surrogate \\udcXX (a byte of a file
    name that is not UTF-8) as the byte \\xXX it stands for, others as Python writes them."""
    code = ord(char)
    if 0xDC80 <= code <= 0xDCFF:
        return f"\\x{code - 0xDC00:02x}"
    if code < 0x80:
        return {"\n": "\\n", "\r": "\\r", "\t": "\\t"}.get(char, f"\\x{code:02x}")
    return f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}"


def one_line(text: str) -> str:
    """The text with every character that is not printable written as an escape: line breaks of
    every kind (LF, CR, U+0085, U+2028, U+2029), controls and lone surrogates. What a comment or
    a cell holds then stays on its line in every reader."""
    return text if text.isprintable() else "".join(c if c.isprintable() else _escape(c) for c in text)


def shell_word(text: str) -> str:
    """The text as one word a POSIX shell reads back as it is: shlex.quote, or bash's $'...' for a
    text with characters that are not printable (a file name holding a line break)."""
    import shlex

    if text.isprintable():
        return shlex.quote(text)
    body = "".join(c if c.isprintable() and c not in "\\'" else ("\\" + c if c in "\\'" else _escape(c)) for c in text)
    return f"$'{body}'"


NOT_A_NUMBER = "—"  # NaN, +-inf and None in tables and Markdown


def change_percent(change: float) -> float:
    """A relative change in percent, to 12 decimals: a typed 10 % is read as 0.1, and 100 * 0.1 is
    10.000000000000002 (evenly spaced changes also leave 2.8e-15 for 0); 12 decimals keep every
    digit a user types (-99.9999999999)."""
    return round(100 * change, 12) + 0.0  # + 0.0: -0.0 is 0


def signed_change(percent: float) -> str:
    """A relative change in percent, signed, to 4 digits, or to 12 where 4 would read -100, a change
    no drive can have: -99.9999999999 stays itself."""
    text = f"{percent:+.4g}"
    return f"{percent:+.12g}" if float(text) <= -100 < percent else text


def share_percent(count: int, total: int) -> str:
    """count of total in percent, to 4 significant digits or as many more as keep a share that is not
    all from reading 100 % (99,999 of 100,000 is 99.999 %) and one that is not none from reading 0 %."""
    if total <= 0:
        return NOT_A_NUMBER
    share = 100 * count / total
    for digits in range(4, 17):
        text = f"{share:.{digits}g}"
        if (float(text) < 100 or count == total) and (float(text) > 0 or count == 0):
            return f"{text} %"
    return f"{share!r} %"


def text_cell(value: Any, unit: str = "") -> str:
    if value is None:
        return NOT_A_NUMBER
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return NOT_A_NUMBER
        return f"{value:.6g}{(' ' + unit) if unit else ''}"
    return f"{value}{(' ' + unit) if unit else ''}"


# -- Markdown ----------------------------------------------------------------------
def plain_text(cell: Any) -> str:
    return cell.plain if hasattr(cell, "plain") else str(cell)


def _markdown_cell(text: str) -> str:
    for char in ("\\", "|", "*", "`", "<"):
        text = text.replace(char, "\\" + char)
    return "<br>".join(one_line(line) for line in text.split("\n"))  # a CR would end the row


def to_markdown(renderables: list) -> str:
    """The tables as GitHub Markdown (for CI job summaries): a bold title, then a pipe table; text as paragraphs."""
    from rich.table import Table

    blocks = []
    for item in renderables:
        if not isinstance(item, Table):
            blocks.append(_markdown_cell(plain_text(item)))
            continue
        lines = [f"**{_markdown_cell(plain_text(item.title))}**", ""] if item.title else []
        headers = [_markdown_cell(plain_text(c.header)) or " " for c in item.columns]
        lines.append("| " + " | ".join(headers) + " |")
        lines.append("|" + "|".join("---:" if c.justify == "right" else "---" for c in item.columns) + "|")
        for row in zip(*(c.cells for c in item.columns)):
            lines.append("| " + " | ".join(_markdown_cell(plain_text(cell)) for cell in row) + " |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks) + "\n"
