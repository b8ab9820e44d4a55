site_name: fleet
site_description: A MAVLink ground station that flies a swarm of fixed-wing aircraft to the source of a scalar field
docs_dir: docs
site_dir: site
strict: true

# docs/api_coverage.py checks that the API reference covers every name fleet exports.
hooks:
  - docs/api_coverage.py
exclude_docs: |
  api_coverage.py

# Everything the build needs is installed with the package's docs extra: no plugin or theme
# feature may fetch from the web (no social cards, no privacy plugin, no web fonts, no
# mkdocstrings inventories).
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - toc.follow
    - search.highlight
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      primary: indigo
      toggle:
        icon: material/brightness-4
        name: Light mode

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]
            heading_level: 3

nav:
  - Home: index.md
  - User guide:
      - What a run looks like: runs.md
      - Missions and keys: missions.md
      - Commands: commands.md
      - Python API: python-api.md
      - Replay: replay.md
      - Parameter sweeps: sweeps.md
      - Trust: trust.md
      - Resilience: resilience.md
      - Beyond the paper: beyond-the-paper.md
  - Measured:
      - Performance: performance.md
      - Resilience, measured: resilience-measured.md
      - Fidelity to the paper: fidelity.md
  - Design:
      - Layers: layers.md
      - The MAVLink profile: mavlink.md
      - Notes on DESIGN.md: design-notes.md
  - API reference: reference.md
