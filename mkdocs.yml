# The documentation site: `pip install -e '.[docs]'`, then `mkdocs serve` (live preview) or
# `mkdocs build --strict` (what CI runs: a broken link, anchor or nav entry fails the build).
site_name: stt-fleet
site_description: >-
  A PX4-style MAVLink SITL quadrotor fleet in Python, flown by the backstepping formation law with
  the state transformation technique (STT).
docs_dir: docs
# the hook's source is not a page of the site
exclude_docs: |
  hooks/

hooks:
  - docs/hooks/cli_reference.py     # writes reference/cli.md from the argparse parsers at build time
  - docs/hooks/parameter_reference.py   # writes reference/parameters.md from the parameter declarations

theme:
  name: material
  font: false                       # system fonts: the site loads no web font
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true

extra_javascript:
  - js/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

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

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Reproduce the paper's figures: tutorials/paper-figures.md
      - Fly from QGroundControl, MAVProxy or MAVSDK: tutorials/clients.md
      - Fly the leader from QGroundControl or MAVSDK: tutorials/fly-the-leader.md
      - Fly missions and flight modes from gcs: tutorials/missions.md
      - Fly the leader with QGroundControl or MAVSDK: tutorials/fly-the-leader.md
      - A sweep on Dask: tutorials/sweep.md
      - Your own law and trajectory: tutorials/your-own-law.md
      - Two machines: tutorials/two-machines.md
      - Lockstep: tutorials/lockstep.md
      - Realism: tutorials/realism.md
  - The model and the laws: model-and-laws.md
  - Reference:
      - CLI: reference/cli.md
      - fleet sim: reference/fleet-sim.md
      - sitl and PX4 compatibility: reference/sitl.md
      - Parameters: reference/parameters.md
      - Airframes, calibration, logs: reference/vehicle-services.md
      - PX4's Zenoh interface: reference/px4-zenoh.md
      - Flight modes and navigation: reference/flight-modes.md
      - Missions and geofence: reference/missions.md
      - fleet up: reference/fleet-up.md
      - gcs and gcs view: reference/gcs.md
      - Logs and ULog: reference/logs.md
      - Faults and failsafes: reference/faults.md
  - Design: design.md
  - Security: zenoh-security.md
  - Performance: performance.md
  - Development and testing: development.md
