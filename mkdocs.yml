site_name: filtered-ik
site_description: Singularity-robust kinematic control of robot arms with the filtered inverse (Vargas, Leite & Costa, MED 2013)
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            separate_signature: true
            show_signature_annotations: true
nav:
  - Overview: index.md
  - Quick start and usage: quickstart.md
  - Browser viewer: viewer.md
  - Physics plant: physics.md
  - Real arms: real-arms.md
  - Results:
      - Reproducing the paper: reproduction.md
      - The singularity benchmark: benchmark.md
      - Performance: performance.md
      - "The method study (issue 19)": method.md
  - Architecture: architecture.md
  - Adding a controller: adding-a-controller.md
  - Extending (controller, task, limit): extending.md
  - Servo: servo.md
  - Teleoperation: teleop.md
  - Bad input: bad_input.md
  - Hardening: hardening.md
  - Threat model: threat-model.md
  - Testing: testing.md
  - Physics benchmark: physics-benchmark.md
  - API:
      - Robots: api/robot.md
      - Tasks: api/tasks.md
      - Estimator: api/estimator.md
      - Limits: api/limits.md
      - Controllers: api/controllers.md
      - Trajectories: api/trajectories.md
      - Simulation: api/sim.md
      - Plants: api/plant.md
      - Servo: api/servo.md
      - Figures and viewer: api/viz.md
      - Experiments: api/experiments.md
      - Errors: api/errors.md
