#!/usr/bin/env bash
# Lint, format check and type check (configured in pyproject.toml; the same as .pre-commit-config.yaml).
# Runs every check and fails if any failed. Needs ruff and mypy: pip install -e ".[test]".
set -uo pipefail
cd "$(dirname "$0")/.."
status=0
ruff check src tests benchmarks tools examples || status=1
ruff format --check src tests benchmarks tools examples || status=1
mypy src || status=1
exit "$status"
