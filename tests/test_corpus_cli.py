"""Every row of the bad-input corpus (tests/corpus/bad_inputs.toml) through the command line.

Each row's input is made in the test's folder (tests/corpus/makers.py); its commands run
in-process (``tbha_core.cli.main``, so the simulated disk faults of tests/corpus/faults.py
reach the writes), with stderr captured at the file descriptor (OpenCV's and FFmpeg's own
writes would show). A bad input must give exactly one ``tbha: error:`` line (besides
progress) holding the row's fragment, a non-zero exit that is not the internal-error 70,
no traceback, every earlier output byte-for-byte and no file left behind, and its traceback
in the log file. An input that is only unusual must succeed, with complete and right
outputs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from corpus.faults import simulate
from corpus.makers import MAKERS, PRECIOUS, Base, Case, build_base, make
from corpus.table import (
    OUTPUTS,
    PROGRESS,
    gui_rows,
    load_rows,
    params,
    placeholders,
    problems,
)

from tbha_core import __version__
from tbha_core.cli import LOG_NAME, main

ROWS = load_rows()


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Base:
    return build_base(tmp_path_factory.getbasetemp() / "corpus-base")


def _run(argv: list[str], fault: str | None, case: Case, capfd) -> tuple[int, list[str], str]:  # type: ignore[no-untyped-def]
    capfd.readouterr()
    with simulate(fault, case.out_dir) as refused:
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own usage errors
            code = int(exc.code or 0)
    if fault:
        assert refused, f"the fault {fault} never struck: the test proves nothing"
    _, err = capfd.readouterr()
    said = [ln for ln in err.splitlines() if ln.strip() and not PROGRESS.match(ln.strip())]
    return code, said, err


def _check_outputs(template: str, case: Case) -> None:
    """After an accepted input: each output the command names is complete and right."""
    from tbha_core.bvh import read_bvh
    from tbha_core.tracks import JointState, read_tracks_csv
    from tbha_core.video import open_video

    named = [p for p in placeholders(template) if p in OUTPUTS]
    assert named, f"{template!r} writes nothing to check"
    for name in named:
        path = case.paths[name]
        assert path.read_bytes() != PRECIOUS, f"{path.name} was not written"
        assert name in case.expect, f"the maker says nothing about {name}"
        frames = case.expect[name]
        if name == "out":
            bvh = read_bvh(path)
            assert bvh.n_frames == frames
            assert np.isfinite(bvh.motion).all()
        elif name == "outvideo":
            with open_video(path) as v:
                assert v.n_frames == frames
        elif name == "tracks":
            tracks = read_tracks_csv(path)
            assert tracks.n_frames == frames
            if case.gap is not None:  # nothing seen in that frame: nothing claimed tracked
                assert not (tracks.state[case.gap] == JointState.TRACKED).any()
                others = np.delete(tracks.state, case.gap, axis=0)
                assert (others == JointState.TRACKED).mean() > 0.9
        if name in case.same_as:
            assert path.read_bytes() == case.same_as[name].read_bytes()
    assert not [n for n in case.listing() if n.endswith(".tmp")], "a temporary file was left"


@pytest.mark.parametrize("row", params(ROWS, "cli"))
def test_cli_row(row, base: Base, tmp_path: Path, capfd, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    case = make(row["id"], tmp_path / "case", base)
    log = tmp_path / "state" / "tbha" / LOG_NAME
    for template in row["cli"]:
        before = case.listing()
        code, said, err = _run(case.fill(template), row.get("fault"), case, capfd)
        assert "Traceback" not in err and "internal error" not in err, err
        if row["cli_outcome"] == "error":
            assert code not in (0, 70), f"exit {code}: {err}"
            assert len(said) == 1, f"{template}: expected one line, got {said}"
            assert said[0].startswith("tbha: error: "), said[0]
            assert row["cli_says"] in said[0], said[0]
            assert case.listing() == before, "a file was changed, left or removed"
            for path, data in case.keep.items():
                assert path.read_bytes() == data, f"{path.name} was damaged"
            text = log.read_text(encoding="utf-8")  # the details went to the log, not to us
            assert f"TBHA {__version__}, Python " in text and "Traceback" in text
            assert row["cli_says"] in text
        else:
            assert code == 0, f"exit {code}: {err}"
            assert all(ln.startswith("tbha: warning: ") for ln in said), said
            if row["cli_says"]:
                assert any(row["cli_says"] in ln for ln in said), said
            _check_outputs(template, case)


def test_every_row_has_a_maker_and_is_run_by_both_tests() -> None:
    ids = [r["id"] for r in ROWS]
    assert len(ids) == len(set(ids)), "two rows share an id"
    assert len(ids) >= 30
    assert set(ids) == set(MAKERS), "rows without a maker, or makers without a row"
    bad = {r["id"]: problems(r) for r in ROWS if problems(r)}
    assert not bad, bad
    ran = [p.values[0]["id"] for p in test_cli_row.pytestmark[0].args[1]]  # type: ignore[attr-defined]
    assert ran == ids  # every row through the CLI
    # ...and through the GUI unless the row says why not (tests/gui/test_corpus_gui.py is
    # parametrized with gui_rows and checks its own parametrization the same way)
    assert {r["id"] for r in gui_rows(ROWS)} | {r["id"] for r in ROWS if r.get("gui_none")} == set(
        ids
    )
    doors = {r["door"] for r in ROWS}
    assert doors == {"video", "suit", "session", "bvh", "output", "value"}


def test_a_crash_is_one_line_and_its_traceback_goes_to_the_log(  # type: ignore[no-untyped-def]
    tmp_path: Path, capfd, monkeypatch
) -> None:
    """A bug (not a bad input) is still one line, pointing at the log that holds the rest."""
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))

    def broken(*args: object, **kwargs: object) -> None:
        raise ZeroDivisionError("the bug")

    monkeypatch.setattr("tbha_core.cli._cmd_export", broken)  # a bug in the command itself
    code = main(["export", str(tmp_path / "p.csv"), "-o", str(tmp_path / "o.bvh")])
    _, err = capfd.readouterr()
    log = tmp_path / "state" / "tbha" / LOG_NAME
    assert code == 70
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "internal error: ZeroDivisionError: the bug" in lines[0] and str(log) in lines[0]
    text = log.read_text(encoding="utf-8")
    assert f"TBHA {__version__}, Python " in text
    assert (
        "Traceback (most recent call last)" in text and 'raise ZeroDivisionError("the bug")' in text
    )


def test_the_log_rotates_and_each_file_starts_with_version_and_platform(tmp_path: Path) -> None:
    import logging

    from tbha_core.errors import LogFile

    path = tmp_path / "logs" / "t.log"  # the folder is made when the first record comes
    handler = LogFile(path)
    logger = logging.getLogger("tbha.test.rotation")
    logger.propagate = False
    logger.addHandler(handler)
    try:
        assert not path.exists()
        for k in range(1300):  # ~1.3 MB: one rotation at 1 MB
            logger.warning("record %d %s", k, "x" * 1000)
    finally:
        logger.removeHandler(handler)
        handler.close()
    old, new = path.with_name("t.log.1"), path
    assert old.stat().st_size <= 1_000_000 and new.stat().st_size < 1_000_000
    for f in (old, new):
        first = f.read_text(encoding="utf-8").splitlines()[0]
        assert f"--- TBHA {__version__}, Python " in first
    assert "record 1299" in new.read_text(encoding="utf-8")


def test_an_unwritable_log_costs_the_user_nothing(tmp_path: Path, capfd, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """The log folder's parent is a file: the error is still one line, and no logging noise."""
    (tmp_path / "state").write_text("not a folder")
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    code = main(["run", str(tmp_path / "none.mp4"), "-o", str(tmp_path / "o.bvh")])
    _, err = capfd.readouterr()
    assert code == 2
    assert err.splitlines() == [
        f"tbha: error: video file not found: {tmp_path / 'none.mp4'}; check the path and the "
        "file name"
    ]
