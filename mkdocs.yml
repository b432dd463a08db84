# The documentation site: `mkdocs build --strict` (tests/test_docs.py builds it
# with warnings as errors). Install with `pip install -e ".[docs]"`.
site_name: spacearm
site_description: Control of space manipulators for active debris removal, in Python
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Your own URDF on a free base: tutorials/urdf-free-base.md
      - A Monte Carlo campaign: tutorials/campaign.md
      - A residual for reinforcement learning: tutorials/rl-residual.md
      - The paper: tutorials/paper.md
      - The capture: tutorials/capture.md
  - The command line: cli.md
  - The physics and its checks:
      - Overview: physics.md
      - The reproduction: reproduction.md
      - Architecture: architecture.md
      - Robots (URDF trees): robots.md
      - The capture mission: mission.md
      - Monte Carlo campaigns: campaigns.md
      - Gymnasium environments: envs.md
      - Paper notes: paper-notes.md
  - API: api.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      # tutorials include their example files verbatim: the code shown is
      # the code the tests run
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
# every broken link or anchor is a warning, so an error under --strict
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
