"""Endpoints parse, call one service function and render (DESIGN §2, STYLE.md convention 1): no
`endpoints.py` imports a repository, SQLAlchemy or the ORM models it would query with. Checked on
the source itself, at module level and inside functions alike."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def imported_names(source: str, filename: str = "<source>") -> set[str]:
    """Every module (and `module.name` of a from-import) that the source imports, anywhere."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(source, filename=filename)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def querying_imports(names: set[str]) -> list[str]:
    """The imports an endpoint must leave to the services: repositories, SQLAlchemy, ORM models."""
    return sorted(
        name
        for name in names
        if name.split(".")[0] == "sqlalchemy"
        or name == "app.models"
        or name.startswith("app.models.")
        or "repository" in name.split(".")
    )


def test_no_endpoint_module_imports_a_repository_sqlalchemy_or_the_models() -> None:
    endpoints = sorted((ROOT / "app").rglob("endpoints.py"))
    assert len(endpoints) >= 4  # accounts, benchmarks, leaderboard, submissions
    offenders = {
        str(path.relative_to(ROOT)): bad
        for path in endpoints
        if (bad := querying_imports(imported_names(path.read_text(encoding="utf-8"), str(path))))
    }
    assert offenders == {}


def test_the_check_sees_each_kind_of_querying_import() -> None:
    source = (
        "from sqlalchemy import select\n"
        "from app.models import Submission\n"
        "from app.submissions import repository\n"
        "def f():\n"
        "    from app.benchmarks.repository import BenchmarkRepository\n"
        "from app.submissions import views\n"
    )
    assert querying_imports(imported_names(source)) == [
        "app.benchmarks.repository",
        "app.benchmarks.repository.BenchmarkRepository",
        "app.models",
        "app.models.Submission",
        "app.submissions.repository",
        "sqlalchemy",
        "sqlalchemy.select",
    ]


def test_benchmarks_import_neither_submissions_nor_the_leaderboard() -> None:
    # Dependencies run one way: benchmarks <- submissions <- leaderboard (DESIGN §2).
    offenders = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in sorted((ROOT / "app" / "benchmarks").rglob("*.py"))
        for name in imported_names(path.read_text(encoding="utf-8"), str(path))
        if name.startswith(("app.submissions", "app.leaderboard"))
    ]
    assert offenders == []
