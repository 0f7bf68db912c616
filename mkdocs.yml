# The documentation site: ./with-venv mkdocs build --strict (into site/), or
# ./with-venv mkdocs serve to read it while editing. Built offline with the built-in
# theme; test/test_docs.py builds it and fails on any warning.
site_name: pusupu
site_description: A ROS 2 Jazzy emulation of the 6PUS-UPU robot's PMAC/DSP control system
docs_dir: docs
site_dir: site
use_directory_urls: false
strict: true

theme:
  name: readthedocs
  # highlight.js would be loaded from a CDN: the site must work offline
  highlightjs: false
  navigation_depth: 3

extra_css:
  - css/extra.css

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - User guide:
      - First run and what comes out: guide/first-run.md
      - Run folders and summary.json: guide/outputs.md
      - Scenarios: guide/scenarios.md
      - Inspecting a live graph: guide/live-graph.md
      - Scripts with the Python API: guide/python-api.md
      - Replaying and analysing a bag: guide/bags.md
      - Comparing controllers: guide/comparing-controllers.md
      - Real time and scheduling: guide/realtime.md
  - Commands:
      - pusupu run: commands/run.md
      - pusupu simulate: commands/simulate.md
      - pusupu dou: commands/dou.md
      - pusupu compare: commands/compare.md
      - pusupu sensitivity: commands/sensitivity.md
      - pusupu analyze: commands/analyze.md
      - pusupu report: commands/report.md
      - pusupu replay: commands/replay.md
      - pusupu bag: commands/bag.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - Design: design.md
  - Known limitations: limitations.md
  - Reference:
      - About the reference: reference/index.md
      - Topics: reference/topics.md
      - Node parameters: reference/parameters.md
      - Summary keys: reference/summary-keys.md
      - Command line: reference/cli.md
      - Packages: reference/packages.md
