site_name: mjfuzzy
site_description: A MuJoCo-backed physics validation harness for indirect adaptive T-S fuzzy control
repo_url: https://github.com/mjfuzzy/mjfuzzy
strict: true
validation:
  anchors: warn
  unrecognized_links: warn
  omitted_files: warn
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
nav:
  - Home: index.md
  - Tutorial:
      - 1. The paper's pendulum: tutorial/pendulum.md
      - 2. The arm and its limit cycle: tutorial/arm.md
      - 3. MuJoCo against the Euler model: tutorial/mujoco-vs-analytic.md
      - 4. Your own robot: tutorial/your-robot.md
      - 5. A mismatch sweep and how to read it: tutorial/mismatch-sweep.md
  - How-to:
      - Videos: howto/videos.md
      - Batches of episodes: howto/batches.md
      - Sweeps on a Dask cluster: howto/dask.md
      - Mismatch experiments and baselines: mismatch.md
      - Disturbances: howto/disturbances.md
      - Breaking points (margins): howto/margins.md
      - LMI certificates and designs, the affine model: howto/lmi-affine.md
      - The MuJoCo models: howto/mujoco-models.md
      - Reproduce the published pages: howto/reproduce.md
  - Reference:
      - Command line: reference/cli.md
      - Scenario files: scenario-files.md
      - Scenario-file keys: reference/scenario-keys.md
      - Sweep-file keys: reference/sweep-keys.md
      - Python API: reference/api.md
      - Architecture: architecture.md
      - "Security: files from elsewhere": security.md
  - Results:
      - Findings: findings.md
      - Third-party robots: robots.md
      - Beyond the paper: beyond.md
      - Speed: speed.md
      - Sweep, pendulum masses: sweep-pendulum_mass-report.md
      - Sweep, arm payload: sweep-arm_payload-report.md
      - Sweep, dm_control cart-pole: sweep-dmc_cartpole_mismatch-report.md
      - Sweep, Gymnasium pendulum: sweep-gym_pendulum_mismatch-report.md
      - Sweep, a push on the cart-pole: sweep-cartpole4_push-report.md
  - The paper's errata: errata.md
  - Tests: testing.md
  - Changelog: changelog.md
