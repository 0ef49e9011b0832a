# pre-commit install   # then every commit runs these; `pre-commit run --all-files` runs them now
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff            # lint (the rules are in pyproject.toml [tool.ruff.lint])
      - id: ruff-format     # formatting, as CI checks it with `ruff format --check`
  - repo: local
    hooks:
      - id: mypy            # the package, with the project's own environment and settings
        name: mypy
        entry: mypy
        language: system
        types: [python]
        pass_filenames: false
