site_name: vlatime
site_description: Predict how fast and how fluently a vision-language-action policy runs under each execution pipeline, before deploying it.
docs_dir: docs
strict: true
exclude_docs: |
  gen/
# Every broken link, anchor included, fails the strict build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn


theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  # The API reference and the charts from reports/ are written at build time
  # (docs/gen/reference.py), so a module that moves needs no page edit.
  - gen-files:
      scripts:
        - docs/gen/reference.py
  - literate-nav:
      nav_file: SUMMARY.md
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # griffe reads the source statically: building the docs imports
          # neither vlatime nor torch.
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 1

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - Metrics: concepts/metrics.md
      - Pipelines: concepts/pipelines.md
      - The closed form: concepts/closed-form.md
      - Networks: concepts/network.md
      - Batch curves: concepts/batch-curves.md
  - Commands:
      - simulate: commands/simulate.md
      - sweep: commands/sweep.md
      - profile: commands/profile.md
      - serve: commands/serve.md
      - validate: commands/validate.md
      - whatif: commands/whatif.md
      - report: commands/report.md
      - plot: commands/plot.md
      - fleet: commands/fleet.md
  - Validation and fidelity: validation.md
  - The wire protocol: wire.md
  - Security: security.md
  - What-if: whatif.md
  - Performance: performance.md
  - Library: library.md
  - Components: components.md
  - Layout: layout.md
  - API reference: reference/
