site_name: swarm
site_description: A Zenoh-networked swarm emulator with an FMU plant
docs_dir: docs
strict: true
exclude_docs: |
  gen/
  _generated/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            show_source: false
            show_root_heading: true
            members_order: source
            docstring_style: sphinx

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Recipes:
      - Reproduce the paper: recipes/reproduce-the-paper.md
      - A delay/loss study: recipes/delay-study.md
      - Radio links: recipes/radio-links.md
      - Faults and joins: recipes/faults-and-joins.md
      - Your own controller: recipes/your-own-controller.md
      - Your own FMU plant: recipes/your-own-plant.md
      - Look at a run: recipes/views.md
      - Containers: recipes/containers.md
      - Across machines: recipes/across-machines.md
      - Security: recipes/security.md
      - "From Python: the API, overrides": recipes/from-python.md
  - Concepts:
      - Process model: concepts/process-model.md
      - Code layout: layout.md
      - The wire: concepts/wire.md
      - Time and clocks: concepts/time.md
      - Rewiring: concepts/rewiring.md
      - Impairments: concepts/impairments.md
      - Failures and clean stops: concepts/failures.md
  - Reference:
      - Scenario files: reference/scenario.md
      - Commands: reference/commands.md
      - Files a run leaves: reference/outputs.md
      - "Verdicts: what consensus means": reference/verdicts.md
      - API: reference/api.md
  - Speed: speed.md
  - Tests: tests.md
  - Assumptions: assumptions.md
