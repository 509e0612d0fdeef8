"""The planner's reference data, kept in the repository: ``tests/data/planner``
(the shared formula set and the sizes other translators give; see its README)."""

from __future__ import annotations

import csv
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data" / "planner"


def shared_rows() -> list[dict[str, str]]:
    """The rows of ``formulas.tsv``: ``id``, ``family``, ``formula``."""
    with (DATA / "formulas.tsv").open() as fh:
        return list(csv.DictReader(fh, delimiter="\t"))


def shared_formulas() -> list[str]:
    """The formulas of ``formulas.tsv``, in order."""
    return [row["formula"] for row in shared_rows()]
