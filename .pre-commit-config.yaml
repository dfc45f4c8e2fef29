# pre-commit install   # once per clone, in the dev environment (pip install -e ".[dev]" pre-commit)
# pre-commit run --all-files
# Every hook is local and runs the dev environment's own tools (language: system): nothing is
# fetched, so this works offline, and the versions are the ones the dev extra installed.
repos:
  - repo: local
    hooks:
      # ruff-pre-commit's two hooks, with the dev extra's ruff instead of a downloaded one
      - id: ruff-check
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi, jupyter]
        require_serial: true
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: system
        types_or: [python, pyi, jupyter]
        require_serial: true
      # mypy runs from the dev environment, not pre-commit's isolated one (mirrors-mypy), so
      # that it sees our dependencies and their types, with pyproject.toml's [tool.mypy]
      - id: mypy
        name: mypy
        entry: python -m mypy
        language: system
        types: [python]
        pass_filenames: false
