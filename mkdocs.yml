site_name: tmaze
site_description: Learn to navigate grid mazes with tabular Q-learning, in Taichi kernels on the CPU
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Getting started: index.md
  - The algorithm and the paper: algorithm.md
  - The terminal UI: tui.md
  - The paper's experiments (bench): bench.md
  - Batch runs, SSH and Dask: batch.md
  - Big mazes: big-mazes.md
  - File formats and exit status: formats.md
  - Python and Gymnasium: python.md
  - API reference: api.md
  - Architecture: architecture.md
  - Performance: performance.md
markdown_extensions:
  - admonition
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
          paths: [.]
          options:
            show_root_heading: false
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            docstring_style: google
            members_order: source
            filters: ["!^_"]
validation:
  links:
    not_found: warn
    anchors: warn
