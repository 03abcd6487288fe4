site_name: delta_arc
site_description: >-
  Adaptive robust control of a Delta robot under fuzzy uncertainty (Wu et al., Appl. Sci. 2020),
  on a MuJoCo closed-chain plant with Pinocchio nominal models.
docs_dir: docs
strict: true
theme:
  name: readthedocs
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Reproducing the paper: reproducing.md
  - The paper: paper.md
  - Model and physics: model.md
  - Python API: api.md
  - Writing your own controller: controllers.md
  - Bring your own closed chain: robots.md
  - Working in Jupyter: jupyter.md
  - Gymnasium environment: gym.md
  - The control callback: callback.md
  - Real-robot effects and robustness: robustness.md
  - Architecture: architecture.md
  - Benchmarks: benchmarks.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            heading_level: 3
validation:
  links:
    anchors: warn
