"""Every script imports the project before MuJoCo-MJX, so MJX's Warp probe stays off stdout."""

import ast
from pathlib import Path

import pytest

SCRIPTS = sorted((Path(__file__).resolve().parents[1] / "scripts").glob("*.py"))
PROJECT = ("envs_mjx", "gcrl_ltl")
PROBING = ("mujoco", "brax")  # importing mujoco.mjx (brax does) runs the probe


def _top_level_imports(path: Path) -> list[str]:
    names = []
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names.append(node.module or "")
    return names


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_the_project_is_imported_before_mujoco_and_brax(script):
    names = [n.split(".")[0] for n in _top_level_imports(script)]
    probing = [i for i, n in enumerate(names) if n in PROBING]
    if not probing:
        return
    project = [i for i, n in enumerate(names) if n in PROJECT]
    assert project and project[0] < probing[0], (
        f"{script.name} imports {names[probing[0]]} before envs_mjx / gcrl_ltl")
