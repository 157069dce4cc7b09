# The documentation site: `make docs` builds it (strict) into $(OUT)/site.
site_name: a4wd1-codegen
site_description: SymPy -> CasADi/C dynamics and control of the Lynxmotion A4WD1 skid-steer robot with its AL5A arm
docs_dir: docs
exclude_docs: |
  hooks/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

# every broken link or anchor fails the strict build
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

hooks:
  - docs/hooks/pages.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            heading_level: 2

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.arithmatex:
      generic: true

extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Models:
      - Overview and conventions: models/index.md
      - paper: models/paper.md
      - rigid_body: models/rigid-body.md
      - skid_steer: models/skid-steer.md
      - AL5A arm (al5a): models/al5a.md
      - mobile_manipulator: models/mobile-manipulator.md
      - Adding a model: models.md
  - The paper:
      - The paper, checked: paper/index.md
      - Errata: paper/errata.md
      - Derived equations: paper/equations.md
      - Dimensional analysis: paper/units.md
  - The robot's own terms:
      - Motors, stack and results: robot.md
      - Sensors: sensors.md
      - The estimator: estimator.md
      - Logs (CSV, MCAP): logs.md
      - Identification: identification.md
  - Validation against MuJoCo: validation.md
  - Performance: performance.md
  - Using the artifacts: usage.md
  - Examples: examples.md
  - Animations: animations.md
  - Quality:
      - Run-time checks: checks.md
      - Robustness: robustness.md
      - Mutation testing: mutation.md
      - Development: development.md
  - Reference:
      - Function contract: reference/contract.md
      - Python API: reference/api.md
