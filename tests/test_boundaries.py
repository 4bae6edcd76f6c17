"""The architecture's import rules (STYLE.md convention 2), checked on the source itself."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCORING_ALLOWED = {"numpy", "scipy", "app"}


def imported_top_levels(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_scoring_imports_only_numpy_scipy_and_stdlib() -> None:
    offenders = []
    for path in sorted((ROOT / "app" / "scoring").rglob("*.py")):
        for name in imported_top_levels(path):
            top = name.split(".")[0]
            outside_scoring = top == "app" and not name.startswith("app.scoring")
            third_party = top not in SCORING_ALLOWED and top not in sys.stdlib_module_names
            if outside_scoring or third_party:
                offenders.append(f"{path.relative_to(ROOT)} imports {name}")
    assert offenders == []


def test_app_never_imports_worker() -> None:
    offenders = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in sorted((ROOT / "app").rglob("*.py"))
        for name in imported_top_levels(path)
        if name.split(".")[0] == "worker"
    ]
    assert offenders == []


def test_boundary_checker_sees_a_forbidden_import(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("import pandas\nfrom worker.tasks import x\n", encoding="utf-8")
    assert imported_top_levels(bad) == {"pandas", "worker.tasks"}


def test_the_cli_parser_imports_no_database_broker_web_or_plot_library() -> None:
    # Every `drivebench` command builds the whole parser; `evaluate` must not pay for the service.
    import subprocess

    heavy = ("sqlalchemy", "celery", "kombu", "fastapi", "matplotlib", "alembic")
    code = f"import sys, app.cli; app.cli.build_parser(); print([m for m in {heavy!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"
