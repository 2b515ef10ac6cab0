# The documentation site: `mkdocs build --strict` (into site/) or `mkdocs serve`; offline,
# no CDN fonts, no plugin that needs the network. The API reference comes from the docstrings.
site_name: personality-swarm
site_description: Agent-based models of robot swarms driven by evolving personality traits, on Mesa 3.5
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Guides:
      - Running a scenario: guide/run.md
      - The report: guide/reproduce.md
      - Browser pages: guide/viz.md
      - Sweeps: guide/sweep.md
      - Explore readings: guide/explore.md
      - Sensitivity: guide/sensitivity.md
      - Calibrate: guide/calibrate.md
      - Discover: guide/discover.md
      - Search the whole space: search.md
      - Check the verdicts: check.md
      - The explorer's test: explore-test.md
      - Writing a scenario, in short: guide/new.md
  - Scenarios:
      - Zero-sum game: scenarios/zero-sum.md
      - The zero-sum options: scenarios/zero-sum-options.md
      - Leaving a room: scenarios/leaving-room.md
      - The leaving-room options: scenarios/leaving-room-options.md
      - Tracking a target: scenarios/tracking.md
      - The tracking reference: scenarios/tracking-reference.md
      - The tracking options: scenarios/tracking-options.md
      - Foraging: scenarios/foraging.md
      - Writing a scenario: writing-a-scenario.md
      - Options declared once: options.md
  - Results:
      - Findings: findings.md
      - Paper notes: paper-notes.md
      - The tracking headlines: tracking-headlines.md
  - Guarantees:
      - Results folders: results-folder.md
      - Reliability: reliability.md
      - Errors and exit codes: errors.md
      - The seam to Mesa: mesa-seam.md
      - The layers of abm: layers.md
      - Performance: performance.md
      - One big mission on every core: parallel.md
      - Fixed costs of a run: fixed-costs.md
      - Mesa's hex grid: upstream/mesa-hexgrid.md
  - API reference:
      - Agents, traits, laws: reference/core.md
      - Games, fields, swarm measures, distributions: reference/games.md
      - The array layer: reference/arrays.md
      - Sweeps: reference/sweep.md
      - Studies: reference/studies.md
      - Report and command line: reference/report.md
      - Browser pages: reference/viz.md
      - Old import paths: reference/moved.md
