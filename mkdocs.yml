site_name: pinstt
site_description: STL task specifications to verified spatiotemporal tubes and input-bounded control
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - The spec language: spec-language.md
  - Case settings: case-settings.md
  - The certificate: certificate.md
  - The tracking proof: tracking-proof.md
  - Custody of the tube: custody.md
  - Reading inputs safely: inputs.md
  - Failures and interrupts: troubleshooting.md
  - The controller on a robot: controller-on-robot.md
  - Running on a cluster: cluster.md
  - The Franka arm: franka.md
  - The two-link arm: two-link.md
  - Adding a robot: adding-a-robot.md
  - Baselines: comparison.md
  - Architecture: architecture.md
  - Benchmarks: benchmarks.md
  - Python API: api.md
  - Working on pinstt: contributing.md
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 3
            docstring_style: numpy
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
