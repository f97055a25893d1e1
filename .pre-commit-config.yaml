# pre-commit hooks: the same lint and format checks as .ci/run (`pre-commit install` once,
# then they run on every commit; `pre-commit run --all-files` runs them on the whole tree).
# The rev pins the ruff release; keep it at the version `pip install -e '.[dev]'` resolves.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff-check
      - id: ruff-format
