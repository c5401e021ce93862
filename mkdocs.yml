# The manual: `mkdocs serve` to read it locally, `mkdocs build --strict` to build it (every link and
# reference must resolve; tests/test_docs.py builds it so). Needs the `docs` extra: pip install -e ".[docs]".
site_name: vtol-sitl
site_description: MAVLink ground tools fly the Wang & Su (2015) VTOL controller in lockstep
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest

nav:
  - Home: index.md
  - Using it:
      - Getting started: getting-started.md
      - Ground stations: ground-stations.md
      - PX4 compatibility: px4-compatibility.md
      - Logs: logs.md
      - Running across hosts: across-hosts.md
  - Testing:
      - Testing your flights in CI: testing-in-ci.md
      - Generated command sequences: testing-sequences.md
  - Studies:
      - Campaigns: campaigns.md
      - Tuning: tuning.md
      - Sensors and estimation: estimation.md
      - The paper: paper.md
  - Facts:
      - Performance: performance.md
      - Security and robustness: security.md
  - Contributing:
      - Architecture and where things go: architecture.md
  - API reference:
      - Vehicle and Fleet: reference/api.md
      - The pytest plugin: reference/pytest-plugin.md
      - The ground station: reference/ground-station.md
      - Campaign specs: reference/campaign-spec.md
  - Changelog: changelog.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: numpy
            preload_modules: [link]
            merge_init_into_class: true
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
