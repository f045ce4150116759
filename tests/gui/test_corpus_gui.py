"""Every row of the bad-input corpus (tests/corpus/bad_inputs.toml) that has a door in the
main window, driven as a user would: File ▸ Open (open_path, which the Open dialog, drag and
drop, Open Recent and the command line all take), the Track button, the colour dock's
Load profile… with its file dialog, and the Export dialog (Ctrl+E) with its fields.

A bad input must give one message (a dialog, or the colour panel's message line) holding the
row's fragment, with no traceback, write nothing, and leave a window that still works (it
exports, or opens the good clip, after). An input that is only unusual must be taken and
give what it should. The logs: every error is in the log file with the version, the
platform and its traceback, and Help ▸ Open Log Folder opens that folder.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from corpus.faults import simulate
from corpus.makers import PRECIOUS, Base, Case, build_base, make
from corpus.table import gui_rows, load_rows, params
from guitest import answer_next_dialog, fill_file_dialog, wait_idle
from PySide6.QtCore import Qt, QUrl
from PySide6.QtGui import QDesktopServices
from PySide6.QtWidgets import QMessageBox

from tbha_core import __version__
from tbha_core.tracks import JointState

ROWS = load_rows()
GUI_ROWS = gui_rows(ROWS)


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Base:
    return build_base(tmp_path_factory.getbasetemp() / "corpus-base")


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def _boxes(w) -> list[QMessageBox]:  # type: ignore[no-untyped-def]
    return [b for b in w.findChildren(QMessageBox) if b.isVisible()]


def _one_message(w, box: QMessageBox | None, says: str) -> None:  # type: ignore[no-untyped-def]
    """``box`` is the one message on screen, holds ``says`` on one line, and no traceback."""
    assert box is not None and box.isVisible(), "no message was shown"
    assert _boxes(w) == [box], [b.text() for b in _boxes(w)]
    line = box.informativeText() or box.text()
    assert says in line, line
    assert "\n" not in line and "Traceback" not in line, line
    assert "unexpected error" not in line, line  # a bug, not a clear message


def _open(qtbot, w, path: Path) -> bool:  # type: ignore[no-untyped-def]
    w.last_error = None
    ok = w.open_path(path)
    if ok:
        wait_idle(qtbot, w.sq, timeout=60000)  # the first frame and its blocks (4K: seconds)
    return ok


def _track(qtbot, w) -> str:  # type: ignore[no-untyped-def]
    """Click Track; the task's outcome, or "refused" if it did not start."""
    button = w.steps_toolbar.widgetForAction(w.track_action)
    started: list[str] = []
    finished: dict[str, str] = {}
    w.sq.taskStarted.connect(lambda name, _label: started.append(name))
    w.sq.taskFinished.connect(lambda name, outcome: finished.setdefault(name, outcome))
    qtbot.mouseClick(button, Qt.MouseButton.LeftButton)
    if "track" not in started:
        return "refused"
    qtbot.waitUntil(lambda: "track" in finished, timeout=60000)
    wait_idle(qtbot, w.sq)
    return finished["track"]


def _still_works(qtbot, w, base: Base) -> None:  # type: ignore[no-untyped-def]
    """After an error the window goes on: the good clip opens."""
    for b in _boxes(w):
        b.close()
    w.sq.session.mark_clean()
    assert _open(qtbot, w, base.clip)
    assert w.sq.n_frames == 10 and not _boxes(w)


def _export_dialog(qtbot, w, base: Base):  # type: ignore[no-untyped-def]
    """Open the base session (tracks and 3D) and the Export dialog, as Ctrl+E does."""
    assert _open(qtbot, w, base.session)
    assert w.export_action.isEnabled()
    qtbot.keyClick(w.view, Qt.Key.Key_E, Qt.KeyboardModifier.ControlModifier)
    dialog = w.export_dialog
    qtbot.waitUntil(dialog.isVisible)
    return dialog


def _export(qtbot, dialog, out: Path, onto: Path | None = None) -> bool:  # type: ignore[no-untyped-def]
    combo = dialog.preset_combo
    combo.setCurrentIndex(combo.findData("onto") if onto is not None else 0)
    if onto is not None:
        dialog.character_edit.setText(str(onto))
    dialog.path_edit.setText(str(out))
    dialog.error_box = None
    qtbot.mouseClick(dialog.export_button, Qt.MouseButton.LeftButton)
    return dialog.error_box is None


# -- the doors ---------------------------------------------------------------------------------
def _door_open(row, case: Case, qtbot, w, base: Base) -> None:  # type: ignore[no-untyped-def]
    target = case.paths[row["gui"].split()[1][1:-1]]
    before = _snapshot(case.folder)
    ok = _open(qtbot, w, target)
    if row["gui_outcome"] == "error":
        assert not ok
        _one_message(w, w.last_error, row["gui_says"])
        assert _snapshot(case.folder) == before
        if case.moved_to is not None:  # File ▸ Open on the video where it is now relocates it
            w.last_error.close()
            assert _open(qtbot, w, case.moved_to)
            assert w.sq.session.video.path == case.moved_to
            assert w.sq.tracks is not None and w.sq.tracks.n_frames == case.frames
            assert w.isWindowModified()  # the new place is not saved until the user saves
            return
        _still_works(qtbot, w, base)
    else:
        assert ok, w.last_error and w.last_error.informativeText()
        assert not _boxes(w)
        assert w.sq.n_frames == case.frames
        assert (w.sq.video.width, w.sq.video.height) == case.size
        assert w.view.shown_frame == 0
        assert w.sq.frame_image(case.frames - 1).shape == (case.size[1], case.size[0], 3)


def _door_track(row, case: Case, qtbot, w, base: Base) -> None:  # type: ignore[no-untyped-def]
    video = case.paths[row["gui"].split()[1][1:-1]]
    assert _open(qtbot, w, video), w.last_error and w.last_error.informativeText()
    if row.get("gui_status"):  # said as soon as the start frame was searched
        qtbot.waitUntil(lambda: row["gui_status"] in w.statusBar().currentMessage())
    outcome = _track(qtbot, w)
    if row["gui_outcome"] == "error":
        assert outcome in ("refused", "failed"), outcome
        _one_message(w, w.last_error, row["gui_says"])
        _still_works(qtbot, w, base)
    else:
        assert outcome == "succeeded" and not _boxes(w)
        tracks = w.sq.tracks
        assert tracks.n_frames == case.frames
        assert (w.sq.video.width, w.sq.video.height) == case.size
        seen = tracks.state != JointState.MISSING
        if case.gap is not None:  # nothing in that frame is claimed tracked
            assert not (tracks.state[case.gap] == JointState.TRACKED).any()
            seen = np.delete(seen, case.gap, axis=0)
        assert seen.mean() > 0.9, seen.sum(axis=0)


def _door_suit(row, case: Case, qtbot, w, base: Base) -> None:  # type: ignore[no-untyped-def]
    panel = w.colour_panel
    assert panel is not None
    assert _open(qtbot, w, base.clip)  # a clip is open, then step 2, Colours
    qtbot.mouseClick(w.steps_toolbar.widgetForAction(w.colours_action), Qt.MouseButton.LeftButton)
    assert panel.isVisible()
    suit_before = w.sq.suit
    answer_next_dialog("", then=fill_file_dialog(case.paths["suit"]))
    qtbot.mouseClick(panel.load_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: bool(panel.message.text()), timeout=10000)
    text = panel.message.text()
    assert row["gui_outcome"] == "error"
    assert row["gui_says"] in text and "\n" not in text and "Traceback" not in text, text
    assert not _boxes(w)  # the panel's line is the one message
    assert w.sq.suit == suit_before  # the bad profile changed nothing
    _still_works(qtbot, w, base)


def _door_onto(row, case: Case, qtbot, w, base: Base) -> None:  # type: ignore[no-untyped-def]
    from tbha_core.bvh import read_bvh

    dialog = _export_dialog(qtbot, w, base)
    out = case.paths["out"]
    ok = _export(qtbot, dialog, out, onto=case.paths["bvh"])
    if row["gui_outcome"] == "error":
        assert not ok
        _one_message(w, dialog.error_box, row["gui_says"])
        assert out.read_bytes() == PRECIOUS
        assert not [n for n in case.listing() if n.endswith(".tmp")]
        dialog.error_box.close()
        retry = case.folder / "retry.bvh"  # the dialog still works: a plain export
        assert _export(qtbot, dialog, retry) and read_bvh(retry).n_frames == 10
    else:
        assert ok, dialog.error_box and dialog.error_box.text()
        assert read_bvh(out).n_frames == case.expect["out"]


def _door_export(row, case: Case, qtbot, w, base: Base) -> None:  # type: ignore[no-untyped-def]
    from tbha_core.bvh import read_bvh

    dialog = _export_dialog(qtbot, w, base)
    before = case.listing()
    with simulate(row.get("fault"), case.out_dir) as refused:
        ok = _export(qtbot, dialog, case.paths["out"])
    assert not ok
    if row.get("fault"):
        assert refused, "the fault never struck: the test proves nothing"
    _one_message(w, dialog.error_box, row["gui_says"])
    assert dialog.isVisible()  # kept open, to choose another file
    assert case.listing() == before
    for path, data in case.keep.items():
        assert path.read_bytes() == data
    dialog.error_box.close()
    if row.get("fault") in ("erofs", "enospc"):  # File ▸ Save As meets the same disk
        dialog.reject()
        session = case.out_dir / "work.tbha"
        with simulate(row["fault"], case.out_dir):
            answer_next_dialog("", then=fill_file_dialog(session))
            w.save_as_action.trigger()
            qtbot.waitUntil(lambda: w.last_error is not None, timeout=10000)
        _one_message(w, w.last_error, row["gui_says"])
        assert w.last_error.text() == "The session was not saved"
        assert case.listing() == before
        w.last_error.close()
        return
    retry = case.folder / "retry.bvh"
    assert _export(qtbot, dialog, retry) and read_bvh(retry).n_frames == 10


DOORS = {
    "open": _door_open,
    "track": _door_track,
    "suit": _door_suit,
    "onto": _door_onto,
    "export": _door_export,
}


@pytest.mark.parametrize("row", params(GUI_ROWS, "gui"))
def test_gui_row(row, base: Base, make_window, qtbot, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    case = make(row["id"], tmp_path / "case", base)
    w = make_window(data_dir=tmp_path / "data")
    w.last_error = None
    DOORS[row["gui"].split()[0]](row, case, qtbot, w, base)
    if row["gui_outcome"] == "error":
        # the details are in the log, with where they came from (the colour panel's line too)
        text = w.log_path.read_text(encoding="utf-8")
        assert row["gui_says"] in text and "Traceback" in text
        assert f"TBHA {__version__}, Python " in text


def test_every_row_with_a_gui_door_is_driven_here() -> None:
    ran = [p.values[0]["id"] for p in test_gui_row.pytestmark[0].args[1]]  # type: ignore[attr-defined]
    assert ran == [r["id"] for r in GUI_ROWS]
    assert {r["gui"].split()[0] for r in GUI_ROWS} <= set(DOORS)
    without = [r for r in ROWS if r["gui"] == "none"]
    assert all(r.get("gui_none") for r in without)  # each says why it has no GUI door
    assert len(ran) + len(without) == len(ROWS)


def test_help_open_log_folder_opens_the_log_folder(
    make_window,
    qtbot,
    monkeypatch,  # type: ignore[no-untyped-def]
    tmp_path: Path,
) -> None:
    opened: list[QUrl] = []
    monkeypatch.setattr(
        QDesktopServices, "openUrl", staticmethod(lambda url: opened.append(url) or True)
    )
    w = make_window(data_dir=tmp_path / "data")
    help_menu = next(a.menu() for a in w.menuBar().actions() if a.text() == "&Help")
    action = next(a for a in help_menu.actions() if a.text().replace("&", "") == "Open Log Folder")
    action.trigger()
    assert [u.toLocalFile() for u in opened] == [str(w.log_path.parent)]
    assert w.log_path.parent == tmp_path / "data" / "logs"


def test_the_window_logs_where_the_command_line_does(monkeypatch, tmp_path: Path) -> None:
    """Outside Qt's test mode the window's log is tbha.log in the platform's log folder,
    beside the command line's tbha-cli.log."""
    from PySide6.QtCore import QStandardPaths

    from app.window import log_location
    from tbha_core.errors import log_folder

    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    QStandardPaths.setTestModeEnabled(False)
    try:
        assert log_location() == log_folder() == tmp_path / "state" / "tbha"
    finally:
        QStandardPaths.setTestModeEnabled(True)


def test_the_open_dialog_takes_the_same_door(
    make_window,
    qtbot,
    base: Base,  # type: ignore[no-untyped-def]
    tmp_path: Path,
) -> None:
    """File ▸ Open's own dialog leads to the door the rows use (open_path)."""
    row = next(r for r in ROWS if r["id"] == "video-text-renamed")
    case = make(row["id"], tmp_path / "case", base)
    w = make_window(data_dir=tmp_path / "data")
    w.last_error = None
    answer_next_dialog("", then=fill_file_dialog(case.paths["video"]))
    w.open_action.trigger()
    qtbot.waitUntil(lambda: w.last_error is not None, timeout=10000)
    _one_message(w, w.last_error, row["gui_says"])
    _still_works(qtbot, w, base)
