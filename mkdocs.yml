site_name: vivae-hyper
site_description: The ViVAE robot-driving simulator as a Gymnasium environment, and HyperNEAT/HyperGP trainers
repo_name: vivae-hyper
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - mkdocs-jupyter:
      execute: false  # shown with the outputs it was saved with; tests/test_examples.py runs it
      include_source: true
      include: ["*.ipynb"]  # not docs/images/make_images.py (the default also renders *.py)
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            merge_init_into_class: true
            filters: ["!^_"]
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
nav:
  - Home: index.md
  - Installation: installation.md
  - Quickstart: quickstart.md
  - Quickstart notebook: quickstart_notebook.ipynb
  - The environment:
      - ViVAE-Road-v0: environment.md
      - Scenarios: scenarios.md
      - Multi-robot: multi_robot.md
      - Fidelity to the original: fidelity.md
  - Trainers:
      - Substrates, adapter, evaluators: trainers.md
      - HyperGP: hypergp.md
      - HyperNEAT and NEAT: hyperneat.md
      - ES-HyperNEAT: eshyperneat.md
      - The CLI: cli.md
      - The Python API: python_api.md
      - "Runs: resume, replay, plots, pictures": runs.md
      - "Quality diversity: behaviour descriptors": quality_diversity.md
      - The PPO baseline: ppo.md
      - Ray clusters: ray.md
  - Results:
      - The paper reproduced: results.md
      - "Generated report: the paper task": study/paper/results.md
      - "The paper task: statistics within the family": study/paper/statistics/statistics.md
      - "Generated report: the bundled road": study/road/results.md
  - Benchmarks: benchmarks.md
  - Architecture: architecture.md
  - API reference:
      - vivae_gym: api/vivae_gym.md
      - hyper_trainers: api/hyper_trainers.md
