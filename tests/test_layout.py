"""The planner's layout: layers that import only downwards, no import cycle, one
error hierarchy, the public names at the top, the old module paths. (That planner
never imports JAX is tested in test_translate.)"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import planner
from planner import errors

ROOT = Path(planner.__file__).resolve().parent
#: Each layer may import the layers before it (and errors), never those after.
LAYERS = ["errors", "formulas", "automata", "planning", "verify"]


def modules() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(("planner",) + parts)] = path
    return out


def imports(path: Path) -> set[str]:
    """The planner modules that ``path`` imports (at any depth of the file)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("planner"):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("planner")}
    return found


def layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def test_layers_import_only_downwards() -> None:
    for module, path in modules().items():
        mine = layer(module)
        if mine is None:
            continue
        for target in imports(path):
            theirs = layer(target)
            assert theirs is None or theirs <= mine, f"{module} imports {target}"


def test_no_import_cycle_between_modules() -> None:
    graph = {m: {t for t in imports(p) if t in modules() and t != m}
             for m, p in modules().items() if not p.name == "__init__.py"}
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in graph.get(m, ()):
            if t not in graph:  # a package: its __init__ only re-exports
                continue
            assert state.get(t) != 1, " -> ".join(path + [t])
            if t not in state:
                visit(t, path + [t])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])
    assert "planner.automata.hoa" not in imports(modules()["planner.automata.buchi"])


def test_every_error_is_a_planner_error_and_a_value_error() -> None:
    classes = [v for v in vars(errors).values() if isinstance(v, type) and
               issubclass(v, Exception) and v.__module__ == errors.__name__]
    assert len(classes) == 8
    assert all(issubclass(c, errors.PlannerError) and issubclass(c, ValueError)
               for c in classes)
    raised = set()
    for path in ROOT.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and any(
                    getattr(b, "id", "").endswith("Error") for b in node.bases):
                raised.add((path.name, node.name))
    assert {name for file, name in raised if file != "errors.py"} == set()


def test_public_names_are_importable_from_planner() -> None:
    for name in planner.__all__:
        assert getattr(planner, name) is not None, name
    for name in ("translate", "parse", "to_hoa", "from_hoa", "Planner", "Monitor"):
        assert name in planner.__all__
    assert callable(planner.translate) and planner.translate("GF a").n_states == 2
    with pytest.raises(AttributeError):
        planner.no_such_name  # noqa: B018


def test_old_module_paths_are_the_new_modules() -> None:
    import planner.conjunctions
    import planner.ltl
    import planner.monitor
    import planner.search

    from planner.planning import conjunctions, monitor, search

    assert planner.search is search and planner.monitor is monitor
    assert planner.conjunctions is conjunctions and planner.ltl is planner.formulas
    assert search.__spec__.name == "planner.planning.search"
    from planner.ltl_semantics import holds
    from planner.search import NoExecutablePlanError, Planner, checked_props  # noqa: F401

    assert holds("F a", [], [{"a"}])
