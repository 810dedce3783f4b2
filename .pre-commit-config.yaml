# Hooks run the tools installed by requirements-dev.txt (language: system), so pre-commit needs no download of its own.
#   pip install -r requirements-dev.txt && pre-commit install
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
      - id: mypy
        name: mypy (prefgrasp_core)
        entry: mypy
        language: system
        pass_filenames: false
        files: ^prefgrasp_core/
