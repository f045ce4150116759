"""The corpus table (bad_inputs.toml) as rows, and what a row's fields may hold."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: pytest's own dependency
    import tomli as tomllib  # type: ignore[no-redef]


TABLE = Path(__file__).with_name("bad_inputs.toml")
DOORS = ("video", "suit", "session", "bvh", "output", "value")
OUTCOMES = ("error", "ok")
GUI_VERBS = ("open", "track", "suit", "onto", "export", "none")
PLACEHOLDERS = (
    "video", "suit", "session", "bvh", "clip", "points", "motion",
    "out", "tracks", "points3d", "outvideo",
)  # fmt: skip
OUTPUTS = ("out", "tracks", "points3d", "outvideo")
FAULTS = ("erofs", "enospc", "enospc:.bvh", "enospc:.npz")
#: A progress line of tbha's text progress bar (stderr when not a terminal).
PROGRESS = re.compile(r"^[^:]+(: [^:]+)?: \d+% \(\d+/\d+\)$")

Row = dict[str, Any]

#: Rows that fail today because of code the corpus tests' owner does not own, by the test
#: they fail in ("cli": tests/test_corpus_cli.py, "gui": tests/gui/test_corpus_gui.py):
#: row id -> the failure, named. None today (bvh-huge: fixed in the reader, 3d3442e).
XFAIL: dict[str, dict[str, str]] = {"cli": {}, "gui": {}}


def load_rows() -> list[Row]:
    with open(TABLE, "rb") as fh:
        return list(tomllib.load(fh)["row"])


def placeholders(template: str) -> list[str]:
    return re.findall(r"\{(\w+)\}", template)


def gui_rows(rows: list[Row]) -> list[Row]:
    return [r for r in rows if r["gui"] != "none"]


def params(rows: list[Row], where: str) -> list[Any]:
    """``rows`` as pytest parameters named by their ids; those in ``XFAIL[where]`` marked as
    strict expected failures with the failure named."""
    known = XFAIL[where]
    return [
        pytest.param(r, id=r["id"], marks=[pytest.mark.xfail(strict=True, reason=known[r["id"]])])
        if r["id"] in known
        else pytest.param(r, id=r["id"])
        for r in rows
    ]


def problems(row: Row) -> list[str]:
    """What is wrong with a row of the table (empty if nothing)."""
    bad = []
    for key in ("id", "door", "kind", "made", "cli", "cli_outcome", "cli_says", "gui"):
        if key not in row:
            bad.append(f"no {key}")
    if bad:
        return bad
    if row["door"] not in DOORS:
        bad.append(f"door {row['door']!r} is not one of {DOORS}")
    if row["cli_outcome"] not in OUTCOMES:
        bad.append(f"cli_outcome {row['cli_outcome']!r}")
    if not row["cli"]:
        bad.append("no CLI command")
    if row["cli_outcome"] == "error" and not row["cli_says"]:
        bad.append("an error row must say what the error line holds")
    for t in row["cli"]:
        unknown = set(placeholders(t)) - set(PLACEHOLDERS)
        if unknown:
            bad.append(f"unknown placeholders {sorted(unknown)} in {t!r}")
    verb = row["gui"].split()[0]
    if verb not in GUI_VERBS:
        bad.append(f"GUI door {verb!r} is not one of {GUI_VERBS}")
    if verb == "none":
        if not row.get("gui_none"):
            bad.append("no GUI door and no gui_none saying why")
    else:
        if row.get("gui_outcome") not in OUTCOMES:
            bad.append(f"gui_outcome {row.get('gui_outcome')!r}")
        if row.get("gui_outcome") == "error" and not row.get("gui_says"):
            bad.append("a GUI error row must say what the message holds")
        if verb in ("open", "track", "suit", "onto") and len(row["gui"].split()) != 2:
            bad.append(f"GUI door {row['gui']!r} needs its file, e.g. 'open {{video}}'")
    if row.get("fault") is not None and row["fault"] not in FAULTS:
        bad.append(f"fault {row['fault']!r} is not one of {FAULTS}")
    return bad
