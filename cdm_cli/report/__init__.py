"""Reports: results -> plain data -> JSON, CSV, Markdown and rich tables. No numerics here.

- `serialize`: results -> dicts, the JSON of each command (``to_dict``);
- `encode`: JSON, CSV and Markdown text, and table cells, with one rule for NaN and +-inf
  (undefined or unbounded): null in JSON, an empty cell in CSV, "—" in tables and Markdown;
- `tables`: rich tables, and fitting them to the terminal;
- `drive`, `general`, `identify`: the same three for the drive as built and `cdm simulate`,
  for loops with several outputs and loop variations, and for `cdm identify`.
"""
