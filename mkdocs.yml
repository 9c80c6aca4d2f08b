site_name: cdm — controller design by the Coefficient Diagram Method
site_description: m-IPD speed control of the elastic two-mass drive, and the CDM polynomial tools
repo_url: ""
strict: true
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
nav:
  - Home: index.md
  - Command groups:
      - The drive: drive.md
      - The drive as built, varied: robustness.md
      - The review page (-f html): review-page.md
      - From a measurement: identify.md
      - Polynomial toolkit: poly.md
      - Any SISO plant: general.md
      - Reproducing the papers: reproduce.md
      - From design to firmware: firmware.md
  - Conventions: conventions.md
  - Input cdm cannot trust: hostile-input.md
  - Departures from the papers: departures.md
  - Python API: api.md
  - Command-line reference: cli.md
  - Benchmarks: benchmarks.md
  - Architecture: architecture.md
  - Development: development.md
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - mkdocs-click
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
validation:
  links:
    not_found: warn
    anchors: warn
