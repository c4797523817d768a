"""The package's layers point one way: no import circles, and the low layers stay low."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """marta module -> marta modules it imports (anywhere in the file, lazily included)."""
    mods = {_module_name(p): p for p in (SRC / "marta").rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text())):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    pkg = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    pkg = pkg[: len(pkg) - (node.level - 1)]
                    base = ".".join([*pkg, base] if base else pkg)
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            for t in targets:
                if t in mods and t != mod and not mod.startswith(t + "."):
                    graph[mod].add(t)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    found, state, stack = [], {}, []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                found.append(stack[stack.index(m) :] + [m])
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)
    return found


def test_no_import_circles():
    assert _cycles(import_graph()) == []


@pytest.mark.parametrize(
    "low, forbidden",
    [
        ("marta.control", ("marta.sim", "marta.rollout", "marta.experiments", "marta.evaluation")),
        ("marta.types", ("marta.sim", "marta.control")),
        ("marta.fitness", ("marta.sim", "marta.control", "marta.rollout")),
        ("marta.optim", ("marta.sim", "marta.control", "marta.rollout", "marta.evaluation")),
        ("marta.sim", ("marta.control", "marta.rollout", "marta.experiments")),
        ("marta.rollout", ("marta.evaluation", "marta.runs", "marta.api", "marta.cli")),
        ("marta.evaluation", ("marta.runs", "marta.api", "marta.cli", "marta.reporting")),
        ("marta.api", ("marta.cli",)),
    ],
)
def test_layers_point_down(low, forbidden):
    g = import_graph()
    for mod, deps in g.items():
        if mod == low or mod.startswith(low + "."):
            bad = [d for d in deps if any(d == f or d.startswith(f + ".") for f in forbidden)]
            assert not bad, f"{mod} imports {bad}"


def test_control_does_not_import_mujoco():
    code = (
        "import sys, marta.control, marta.control.decoupled, marta.types, marta.fitness, "
        "marta.optim; print('mujoco' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_import_marta_is_light():
    code = "import sys, marta; print(marta.__version__, 'mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split()[1] == "False"
