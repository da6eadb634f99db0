# The documentation site: `.ci/docs` builds it strictly (every warning an error) into site/.
# Deps: pip install ".[docs]". Locally: mkdocs serve.
site_name: fbswarm
site_description: Plan arm motions of a free-floating space robot that disturb its base least
docs_dir: docs
site_dir: site
strict: true
# The griffe extension in docs/_griffe is code for the build, not a page.
exclude_docs: |
  _griffe/

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      toggle:
        icon: material/brightness-7
        name: dark mode
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      toggle:
        icon: material/brightness-4
        name: light mode

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Plan a URDF robot: tutorials/urdf-robot.md
      - A sweep on a Dask cluster: tutorials/dask-sweep.md
      - The disturbance–duration front: tutorials/front.md
  - User guide:
      - Command line and outputs: guide/command-line.md
      - Robots and URDF import: guide/robots.md
      - Planning: guide/planning.md
      - Whole-motion objectives and retiming: guide/objectives.md
      - Joint torques and torque limits: guide/torques.md
      - Swarm optimizers: guide/optimizers.md
      - Validation against MuJoCo: guide/validation.md
  - Background:
      - Physics and conventions: physics.md
      - The paper, reproduced: paper.md
      - Measured results: results.md
      - Speed: speed.md
  - API reference:
      - api/index.md
      - Planning: api/planning.md
      - Robot, kinematics, rollouts: api/physics.md
      - Optimizers: api/optimize.md
      - Sweeps, fronts, validation, animation, reports: api/experiments.md
      - Errors: api/errors.md

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: true
  - pymdownx.inlinehilite
  - pymdownx.superfences

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # Static analysis only: griffe reads python/fbswarm (the .py files and the stub
          # _core.pyi), never the compiled extension, so the reference is the same with or
          # without a built _core in the tree (CI installs the package into site-packages).
          # The extension's docstrings come from src/python/*.rs (docs/_griffe/docstrings.py).
          paths: [python]
          options:
            allow_inspection: false
            extensions:
              - docs/_griffe/docstrings.py:FbswarmDocstrings
            docstring_style: numpy
            show_root_heading: true
            show_if_no_docstring: true
            show_attribute_values: false
            show_root_full_path: false
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]
            heading_level: 2
