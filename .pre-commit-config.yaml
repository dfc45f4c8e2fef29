# pre-commit install   # once per clone, in the dev environment (pip install -e ".[dev]" pre-commit)
# pre-commit run --all-files
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8  # the dev environment's ruff: ruff --version
    hooks:
      - id: ruff-check
      - id: ruff-format
  # mypy runs from the dev environment, not pre-commit's isolated one (mirrors-mypy), so that it
  # sees our dependencies and their types, with pyproject.toml's [tool.mypy] (files and strictness)
  - repo: local
    hooks:
      - id: mypy
        name: mypy
        entry: python -m mypy
        language: system
        types: [python]
        pass_filenames: false
