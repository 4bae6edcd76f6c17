"""The architecture's import rules (STYLE.md convention 2, docs/architecture.md), checked on the
source itself: every `import` statement counts, at module level, under `if TYPE_CHECKING:` and
inside functions, so a lazy import cannot hide an edge."""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCORING_ALLOWED = {"numpy", "scipy", "app"}

# The worker's modules in import order: each may import only modules later in the list (and app).
WORKER_IMPORT_ORDER = (
    "worker.celery_app",
    "worker.tasks",
    "worker.sweeper",
    "worker.observability",
    "worker.heartbeat",
    "worker.runtime",
)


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


# --------------------------------------------------------------------------------------------------
# The module graph of app/ and worker/


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def module_graph(root: Path, packages: Iterable[str] = ("app", "worker")) -> dict[str, set[str]]:
    """module → the modules of `packages` it imports anywhere in its source. `from a.b import c`
    is an edge to `a.b.c` when that is a module, else to `a.b`; a name that is no module of the
    tree resolves to its nearest enclosing one (`import app.x.y` → `app.x` if only that exists).
    Implicit parent-package imports are not edges: Python has the parent in sys.modules already."""
    paths = {module_name(p, root): p for top in packages for p in sorted((root / top).rglob("*.py"))}

    def resolve(name: str) -> str | None:
        while name and name not in paths:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for module, path in paths.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
        targets: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets.update(t for alias in node.names if (t := resolve(alias.name)))
            elif isinstance(node, ast.ImportFrom):
                base = package[: len(package) - node.level + 1] if node.level else []
                source = ".".join([*base, *([node.module] if node.module else [])])
                for alias in node.names:
                    submodule = f"{source}.{alias.name}"
                    target = submodule if submodule in paths else resolve(source)
                    if target:
                        targets.add(target)
        targets.discard(module)
        graph[module] = targets
    return graph


def import_cycles(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan, iterative), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in graph:
                    continue
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    components.append(sorted(component))
    return sorted(components)


def edges(graph: Mapping[str, set[str]]) -> set[tuple[str, str]]:
    return {(a, b) for a, targets in graph.items() for b in targets}


def in_package(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


GRAPH = module_graph(ROOT)


def test_no_import_cycle_among_the_modules_of_app_and_worker() -> None:
    assert import_cycles(GRAPH) == []


def test_benchmarks_and_submissions_never_import_leaderboard() -> None:
    offenders = {
        (a, b)
        for a, b in edges(GRAPH)
        if (in_package(a, "app.benchmarks") or in_package(a, "app.submissions"))
        and in_package(b, "app.leaderboard")
    }
    assert offenders == set()


def test_benchmarks_never_import_submissions() -> None:
    offenders = {
        (a, b)
        for a, b in edges(GRAPH)
        if in_package(a, "app.benchmarks") and in_package(b, "app.submissions")
    }
    assert offenders == set()


def test_core_never_imports_embedded() -> None:
    offenders = {
        (a, b) for a, b in edges(GRAPH) if in_package(a, "app.core") and in_package(b, "app.embedded")
    }
    assert offenders == set()


def test_core_imports_only_core_and_the_models() -> None:
    # Core serves every domain; it may use the ORM (stored files, migrations), nothing above it.
    offenders = {
        (a, b)
        for a, b in edges(GRAPH)
        if in_package(a, "app.core") and not (in_package(b, "app.core") or in_package(b, "app.models"))
    }
    assert offenders == set()


def test_worker_imports_run_celery_app_then_tasks_then_sweeper() -> None:
    rank = {module: position for position, module in enumerate(WORKER_IMPORT_ORDER)}
    assert set(rank) == {m for m in GRAPH if in_package(m, "worker") and m != "worker"}
    backwards = {(a, b) for a, b in edges(GRAPH) if a in rank and b in rank and rank[b] <= rank[a]}
    assert backwards == set()


def test_app_imports_no_worker_module_even_lazily() -> None:
    offenders = {(a, b) for a, b in edges(GRAPH) if in_package(a, "app") and in_package(b, "worker")}
    assert offenders == set()


def test_cycle_finder_sees_a_cycle_through_a_function_level_import(tmp_path: Path) -> None:
    package = tmp_path / "app" / "pkg"
    package.mkdir(parents=True)
    (tmp_path / "app" / "__init__.py").write_text("", encoding="utf-8")
    (package / "__init__.py").write_text("", encoding="utf-8")
    (package / "a.py").write_text("from app.pkg import b\n", encoding="utf-8")
    (package / "b.py").write_text("def f():\n    from . import c\n", encoding="utf-8")
    (package / "c.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import app.pkg.a\n", encoding="utf-8"
    )
    (package / "d.py").write_text("from app.pkg.a import something\n", encoding="utf-8")
    graph = module_graph(tmp_path, packages=("app",))
    assert graph["app.pkg.a"] == {"app.pkg.b"}
    assert graph["app.pkg.b"] == {"app.pkg.c"}
    assert graph["app.pkg.c"] == {"app.pkg.a"}
    assert graph["app.pkg.d"] == {"app.pkg.a"}
    assert import_cycles(graph) == [["app.pkg.a", "app.pkg.b", "app.pkg.c"]]
    assert import_cycles({"x": {"y"}, "y": set(), "z": {"z"}}) == []


PLOTS_ALLOWED_APP = ("app.plots", "app.scoring", "app.core.errors")


def test_plots_are_pure_drawing_code_with_no_database_or_submissions() -> None:
    # app/plots draws from plain values (app.plots.inputs); who may see what is decided before.
    offenders = []
    for path in sorted((ROOT / "app" / "plots").rglob("*.py")):
        for name in imported_top_levels(path):
            top = name.split(".")[0]
            inside = top == "app" and not name.startswith(PLOTS_ALLOWED_APP)
            third_party = top not in {"numpy", "matplotlib", "app"} and top not in sys.stdlib_module_names
            if inside or third_party:
                offenders.append(f"{path.relative_to(ROOT)} imports {name}")
    assert offenders == []


def test_the_worker_imports_matplotlib_only_when_it_draws() -> None:
    import subprocess

    code = "import sys, worker.tasks; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"
