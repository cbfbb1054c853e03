# ruff on the files of each commit, as CI runs it on the tree (.ci/run): `pip install pre-commit &&
# pre-commit install`. rev: the ruff that the test extra installed when this was written; keep it
# at the version CI runs (`ruff --version`), so that both format alike.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff-check
        args: [--fix]
      - id: ruff-format
