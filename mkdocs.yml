site_name: graspkit
site_description: Quasi-static analysis of robotic hands underactuated by soft synergies
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            heading_level: 3
            docstring_style: sphinx
            show_signature_annotations: false
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
exclude_docs: |
  hooks.py
  json_keys.py
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Bring your own hand: own-hand.md
  - The paper's example: guides/paper-example.md
  - Guides:
      - Validation: guides/validation.md
      - Contact models: guides/contact-models.md
      - Quality and forces: guides/quality.md
      - Steering: guides/steering.md
      - Actuation chains: guides/actuation.md
      - Batches and Ray: guides/batches.md
      - Interop: guides/interop.md
      - Symbolic GEROME-B: guides/symbolic.md
      - Performance: guides/performance.md
  - Reference:
      - Commands: reference/cli.md
      - Spec keys: reference/spec.md
      - JSON output: reference/json.md
      - Python API: reference/api.md
      - Code layout: reference/layout.md
