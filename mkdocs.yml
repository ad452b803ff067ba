# The documentation site: `mkdocs build --strict` (tests/test_docs.py builds it the same way).
# Install with: .venv/bin/pip install ".[docs]"; preview with: .venv/bin/mkdocs serve
site_name: ornithopter
site_description: Nonlinear multibody flight dynamics of flapping-wing aircraft
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false   # the built site also works opened from disk (file://)

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

exclude_docs: |
  figures/*.py

hooks:
  - tools/mkdocs_hooks.py

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.arithmatex

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            # a `#:` comment above a constant is its docstring (the package's convention)
            extensions: [tools/griffe_comment_docstrings.py]
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: false
            separate_signature: true
            # a module's page shows its face: the names in its __all__ (tests/test_package_layout.py)
            filters: public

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
  - Conventions: conventions.md
  - Vehicle files: vehicle-files.md
  - Mass properties: mass-properties.md
  - Dynamics: dynamics.md
  - Aerodynamics: aerodynamics.md
  - Fidelity and plausibility: fidelity.md
  - Scenarios: scenarios.md
  - Flight: flight.md
  - Simulation core: simulation.md
  - Sensors: sensors.md
  - Flight control and stability: control.md
  - Orbit families: orbits.md
  - Orbit search and continuation: continuation.md
  - Sweeps and Monte Carlo: sweeps.md
  - System identification: identification.md
  - 3-D view and renders: viewer.md
  - Exchange (MJCF, URDF, netCDF): exchange.md
  - Input ranges and checks: inputs.md
  - Result folders and exit codes: outputs.md
  - Learning to fly (Gymnasium): learning.md
  - Tutorial: tutorial.md
  - API reference:
      - ornithopter: api/index.md
      - vehicle: api/vehicle.md
      - dynamics and kinematics: api/dynamics.md
      - aero: api/aero.md
      - control: api/control.md
      - sim: api/sim.md
      - scenario, trim, flight: api/flight.md
      - viewer: api/viewer.md
      - envs: api/envs.md
      - studies, identification, outputs: api/analysis.md
