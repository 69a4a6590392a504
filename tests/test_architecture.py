"""House rules: lint, import layers, module size, start-up cost, one job registry.

These run the project's own checkers (ruff, import-linter) so that CI fails
on a lint, format or layering violation, not only on a wrong number.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
MAX_LINES = 600


def tool(name: str) -> str:
    """A console script of this environment (next to the interpreter), else on PATH."""
    beside = Path(sys.executable).parent / name
    found = str(beside) if beside.exists() else shutil.which(name)
    if found is None:
        pytest.fail(f"{name} is not installed: pip install '.[test]'")
    return found


def run(*command: str) -> subprocess.CompletedProcess:
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True)


def test_ruff_check():
    result = run(tool("ruff"), "check", ".")
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format():
    result = run(tool("ruff"), "format", "--check", ".")
    assert result.returncode == 0, result.stdout + result.stderr


def test_import_contracts():
    """Layers of the engine, the engine free of terminal code, the faces through the jobs."""
    result = run(tool("lint-imports"), "--no-cache")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "broken" in result.stdout and " 0 broken" in result.stdout


def engine_graph():
    import grimp

    return grimp.build_graph("core", cache_dir=None)


def test_no_import_cycles_in_the_engine():
    """No two engine modules import each other, directly or through others.

    A package importing its own modules (its ``__init__`` re-exports) is not
    a cycle; everything else, function-local imports included, counts.
    """
    graph = engine_graph()
    modules = sorted(graph.modules)

    def edges(module: str) -> set[str]:
        out = set(graph.find_modules_directly_imported_by(module))
        if module in graph.modules and graph.find_children(module):  # a package
            out = {m for m in out if not m.startswith(module + ".")}
        return {m for m in out if m.startswith("core")}

    # Tarjan's strongly connected components, iteratively.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []
    counter = 0
    for root in modules:
        if root in index:
            continue
        work = [(root, iter(sorted(edges(root))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        component.append(top)
                        if top == node:
                            break
                    if len(component) > 1:
                        cycles.append(sorted(component))
                continue
            if child not in index:
                index[child] = low[child] = counter
                counter += 1
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(edges(child)))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    assert not cycles, cycles


def test_engine_modules_are_small():
    sizes = {
        str(p.relative_to(ROOT)): len(p.read_text().splitlines())
        for p in (ROOT / "core").rglob("*.py")
    }
    assert {k: v for k, v in sizes.items() if v > MAX_LINES} == {}


def test_no_pointers_outside_the_repository():
    """Docstrings point to docs/, never to background notes that are not in the repo."""
    offenders = [
        f"{p.relative_to(ROOT)}:{i}"
        for folder in ("core", "flaptui")
        for p in (ROOT / folder).rglob("*.py")
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if re.search(r"design\.md|formulas\.md", line)
    ]
    assert not offenders
    assert (ROOT / "docs" / "conventions.md").exists()


def imported_after(statement: str) -> set[str]:
    code = f"import sys; {statement}; print(' '.join(sorted(sys.modules)))"
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    return set(result.stdout.split())


@pytest.mark.parametrize("statement", ["import flaptui.cli", "import core", "import core.jobs"])
def test_start_up_loads_no_control_code(statement):
    """The CLI starts without python-control, slycot or scipy.signal (they take ~1.5 s)."""
    loaded = imported_after(statement)
    heavy = {m for m in loaded if m.split(".")[0] in ("control", "slycot")}
    heavy |= {m for m in loaded if m.startswith("scipy.signal")}
    assert not heavy, sorted(heavy)[:5]


def test_engine_imports_without_terminal_libraries():
    code = (
        "import sys, importlib, pkgutil, core\n"
        "for m in pkgutil.walk_packages(core.__path__, 'core.'):\n"
        "    importlib.import_module(m.name)\n"
        "bad = {'textual', 'typer', 'rich', 'plotext', 'textual_plotext', 'click', 'flaptui'}\n"
        "bad &= {n.split('.')[0] for n in sys.modules}\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_lazy_exports_resolve():
    import core

    for name in core.__all__:
        assert getattr(core, name) is not None, name


def test_every_job_has_a_command_and_an_app_action():
    """The CLI and the app are built from one registry: no job is missing from either."""
    from core.jobs import JOBS
    from flaptui.app import JOBS as APP_JOBS
    from flaptui.app import FlaptuiApp, FlaptuiCommands
    from flaptui.cli import app as cli

    commands = {c.name or c.callback.__name__ for c in cli.registered_commands}
    palette = {action for _, action, _ in FlaptuiCommands.COMMANDS}
    for name, job in JOBS.items():
        assert job.command in commands, job.command
        if job.stored:
            assert name in APP_JOBS and f"run_{name}" in palette
            assert hasattr(FlaptuiApp, f"action_run_{name}"), name


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"```sh\n(.*?)```", text, re.S)
    assert block, "README must open with a sh block of the two commands"
    return [line.strip() for line in block.group(1).splitlines() if line.strip()]


def test_ci_runs_exactly_the_readme_test_command():
    commands = readme_commands()
    assert len(commands) == 2
    ci = (ROOT / ".ci" / "run").read_text()
    assert commands[1] in ci
