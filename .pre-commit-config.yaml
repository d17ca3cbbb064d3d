# The same checks as tools/lint.sh, with the ruff and mypy of the project's environment
# (pip install -e ".[test]"), so that pre-commit and the script agree on versions.
#   pip install pre-commit && pre-commit install     # then they run on every commit
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check
        language: system
        types: [python]
        files: ^(src|tests|benchmarks|tools|examples)/
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check
        language: system
        types: [python]
        files: ^(src|tests|benchmarks|tools|examples)/
      - id: mypy
        name: mypy src
        entry: mypy src
        language: system
        pass_filenames: false
        files: ^src/
