site_name: distracting-envs-core
site_description: Distracting Control Suite and Robosuite door environments for Gymnasium, and CoReSAC for Stable-Baselines3
docs_dir: docs
strict: true
# The griffe extension for the API pages is code, not a page.
exclude_docs: |
  griffe_rst.py

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - Environments:
      - Distracting Control Suite: environments/dcs.md
      - Robosuite door: environments/door.md
  - CoReSAC: coresac.md
  - SAC+RAD baseline: radsac.md
  - Training and evaluation: training.md
  - Sweeps: sweeps.md
  - Performance: benchmarks.md
  - Results:
      - First CPU table: results-first-cpu-table.md
      - Second CPU table: results-second-cpu-table.md
      - The paper's budget: results-paper-budget.md
      - bf16 against fp32: results-bf16.md
      - Six DCS tasks: results-six-tasks.md
      - The door: results-door.md
  - Troubleshooting: troubleshooting.md
  - API reference:
      - sb3_core: api/sb3_core.md
      - distracting_envs: api/distracting_envs.md
  - Contributing code: developing.md
  - Contributing to the docs: contributing.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            extensions:
              - docs/griffe_rst.py:RstToMarkdown
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
