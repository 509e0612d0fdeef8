"""The module paths of the flat layout (before ``formulas/``, ``automata/`` and
``planning/``), kept importable: ``import planner.search`` gives the very module
``planner.planning.search`` (the same object, so ``monkeypatch.setattr`` on either
name changes both).

New code should import the new paths; :data:`ALIASES` says where each old module went.
``planner.translate`` is not an alias: it is the function :func:`planner.translate`.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from types import ModuleType

ALIASES = {
    "planner.ltl": "planner.formulas",
    "planner.ltl_ast": "planner.formulas.ast",
    "planner.ltl_parse": "planner.formulas.parser",
    "planner.ltl_simplify": "planner.formulas.simplifier",
    "planner.ltl_implication": "planner.formulas.implication",
    "planner.ltl_semantics": "planner.formulas.semantics",
    "planner.cube": "planner.automata.cube",
    "planner.buchi": "planner.automata.buchi",
    "planner.hoa": "planner.automata.hoa",
    "planner.vwaa": "planner.automata.vwaa",
    "planner.gba": "planner.automata.tgba",
    "planner.degen": "planner.automata.degen",
    "planner.reduce": "planner.automata.reduce",
    "planner.simulation": "planner.automata.simulation",
    "planner.graph": "planner.planning.graph",
    "planner.search": "planner.planning.search",
    "planner.conjunctions": "planner.planning.conjunctions",
    "planner.monitor": "planner.planning.monitor",
}


class _AliasFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the old names and loads them as the new modules."""

    def __init__(self) -> None:
        self._specs: dict[str, importlib.machinery.ModuleSpec] = {}

    def find_spec(self, name, path=None, target=None) -> importlib.machinery.ModuleSpec | None:
        if name not in ALIASES:
            return None
        return importlib.util.spec_from_loader(name, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        module = importlib.import_module(ALIASES[spec.name])
        self._specs[spec.name] = module.__spec__  # the import system overwrites it
        return module

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run (the new module is loaded); give it its own spec back."""
        module.__spec__ = self._specs.pop(module.__spec__.name)


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())
