"""The Session model (tbha_core.session) on its own: no Qt. Events, dirtiness, the file
format's round trip, and the one-line errors of bad, newer and orphaned session files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from session_builders import StandInVideo, filled_session

from tbha_core.errors import SessionError
from tbha_core.session import (
    SCHEMA_VERSION,
    MissingVideoError,
    Session,
    VideoRef,
    find_recovery,
    problem_starts,
    problems,
    write_recovery,
)
from tbha_core.skeleton import INDEX, N_JOINTS
from tbha_core.tracks import JointState, Tracks2D


def _session(tmp_path: Path) -> Session:
    """20 frames, the left hand corrected on frame 12, viewing frame 9."""
    return filled_session(tmp_path)


def _opener(path: Path) -> StandInVideo:
    return StandInVideo(path)


def test_events_fire_per_concern_and_mark_dirty(tmp_path: Path) -> None:
    s = Session()
    seen: list[str] = []
    for c in ("video", "labels", "corrections", "tracks", "dirty", "frame", "settings"):
        s.events.connect(c, lambda c=c: seen.append(c))
    s.set_video(VideoRef.of(StandInVideo(tmp_path / "a.mp4")))
    assert "video" in seen and "dirty" in seen and s.is_dirty
    seen.clear()
    s.set_frame(3)
    assert seen == ["frame"]  # looking around is not a change
    s.swap_labels(1, 2)
    assert seen[-1] == "labels"
    s.set_settings(height=1.80)
    assert seen[-1] == "settings"
    with pytest.raises(ValueError, match="unknown session concern"):
        s.events.connect("nope", lambda: None)


def test_a_correction_shows_in_the_tracks_at_once(tmp_path: Path) -> None:
    s = _session(tmp_path)
    r = s.tracks.row_of(12)
    assert s.tracks.state[r, INDEX["l_hand"]] == JointState.CORRECTED
    assert tuple(s.tracks.xy[r, INDEX["l_hand"]]) == (101.25, 77.5)
    assert s.correction(12, INDEX["l_hand"]) == (101.25, 77.5)
    s.remove_correction(12, INDEX["l_hand"])
    assert s.corrections == {}


def test_save_and_load_restore_the_exact_state(tmp_path: Path) -> None:
    s = _session(tmp_path)
    path = tmp_path / "work.tbha"
    s.save(path)
    assert not s.is_dirty
    text = path.read_text(encoding="utf-8")
    d = json.loads(text)
    assert d["version"] == SCHEMA_VERSION == 2 and d["format"] == "tbha-session"
    assert d["video"]["path"] == "clip.mp4"  # beside the session: relative
    assert d["corrections"] == {"12": {"l_hand": [101.25, 77.5]}}
    assert d["tracks"]["state"][3][5] == "m"
    assert text.count("\n") < 400  # one frame per line, readable
    t, _ = Session.load(path, opener=_opener)
    assert not t.is_dirty
    assert t.video.path == (tmp_path / "clip.mp4").resolve()
    np.testing.assert_array_equal(t.labels, s.labels)
    np.testing.assert_array_equal(t.tracks.xy, s.tracks.xy)
    np.testing.assert_array_equal(t.tracks.state, s.tracks.state)
    np.testing.assert_array_equal(t.tracks.confidence, s.tracks.confidence)
    np.testing.assert_array_equal(t.points.xyz, s.points.xyz)
    np.testing.assert_array_equal(t.points.bone_lengths, s.points.bone_lengths)
    np.testing.assert_array_equal(t.points.confidence, s.points.confidence)
    assert t.points.confidence[4, 6] == 0.0 and 0 < t.points.confidence[4, 5] < 1
    assert t.camera.to_dict() == s.camera.to_dict()
    assert t.settings == s.settings and t.suit == s.suit
    assert t.corrections == s.corrections and t.frame == 9 and not t.points_stale


def test_a_moved_session_finds_its_video_beside_it(tmp_path: Path) -> None:
    s = _session(tmp_path)
    s.save(tmp_path / "work.tbha")
    moved = tmp_path / "moved"
    moved.mkdir()
    (tmp_path / "work.tbha").rename(moved / "work.tbha")
    (tmp_path / "clip.mp4").rename(moved / "clip.mp4")
    t, _ = Session.load(moved / "work.tbha", opener=_opener)
    assert t.video.path == (moved / "clip.mp4").resolve()


def test_missing_video_names_the_path_and_how_to_relocate(tmp_path: Path) -> None:
    s = _session(tmp_path)
    s.save(tmp_path / "work.tbha")
    (tmp_path / "clip.mp4").unlink()
    with pytest.raises(MissingVideoError, match=r"clip\.mp4 is missing; use File ▸ Open") as e:
        Session.load(tmp_path / "work.tbha", opener=_opener)
    assert e.value.video_path.name == "clip.mp4"
    elsewhere = tmp_path / "found.mp4"
    t, _ = Session.load(tmp_path / "work.tbha", video_path=elsewhere, opener=_opener)
    assert t.video.path == elsewhere and t.tracks is not None
    with pytest.raises(SessionError, match="not the session's video: it has 5 frames"):
        Session.load(
            tmp_path / "work.tbha", video_path=elsewhere, opener=lambda p: StandInVideo(p, n=5)
        )


@pytest.mark.parametrize(
    "edit,message",
    [
        (lambda t: t[: len(t) // 2], r"line \d+: not valid JSON"),
        (lambda t: t.replace('"version": 2', '"version": 7'), r"newer TBHA .* update TBHA"),
        (lambda t: t.replace('"format": "tbha-session"', '"format": "x"'), "is not a TBHA session"),
        (
            lambda t: t.replace('"l_hand": [101.25, 77.5]', '"l_wrist": [1, 2]'),
            "corrections: frame 12: unknown joint 'l_wrist'",
        ),
        (lambda t: t.replace('"height": 1.62', '"height": 17'), "settings: actor height"),
        # found by fuzzing (TBHA_FUZZ=long): an integer too large for a float crashed
        (
            lambda t: t.replace('"hfov_deg": 70.0', '"hfov_deg": 1' + "0" * 400),
            r"settings: hfov_deg must be a positive number or unset, got 1000.*\.\.\.$",
        ),
        (lambda t: t.replace('"n_frames": 20', '"n_frames": 2'), r"frame 12 is outside the video"),
        (lambda t: t.replace('"state": [', '"sate": ['), "tracks: 'state' is missing"),
    ],
)
def test_bad_or_newer_files_raise_one_clear_line(tmp_path: Path, edit, message) -> None:  # type: ignore[no-untyped-def]
    s = _session(tmp_path)
    path = tmp_path / "work.tbha"
    s.save(path)
    path.write_text(edit(path.read_text(encoding="utf-8")), encoding="utf-8")
    with pytest.raises(SessionError, match=message) as e:
        Session.load(path, opener=_opener)
    assert "\n" not in str(e.value)


def test_recovery_copy_knows_its_session_and_whether_it_is_newer(tmp_path: Path) -> None:
    s = _session(tmp_path)
    s.save(tmp_path / "work.tbha")
    s.add_correction(5, 0, (1.0, 2.0))
    rec = write_recovery(s, tmp_path / "recovery")
    (found,) = list(find_recovery(tmp_path / "recovery"))
    assert found.path == rec and found.session_path == (tmp_path / "work.tbha").resolve()
    assert found.newer_than_session
    t, _ = Session.load(rec, opener=_opener)
    assert t.is_dirty and t.path == (tmp_path / "work.tbha").resolve()
    assert t.correction(5, 0) == (1.0, 2.0)
    import os

    os.utime(tmp_path / "work.tbha", (found.written + 10, found.written + 10))
    assert not next(find_recovery(tmp_path / "recovery")).newer_than_session


def test_problems_are_missing_unsure_or_jumping_joints() -> None:
    xy = np.tile(np.arange(N_JOINTS, dtype=float)[None, :, None] * 20, (6, 1, 2))
    conf = np.ones((6, N_JOINTS))
    state = np.zeros((6, N_JOINTS), np.uint8)
    state[2, 1], xy[2, 1] = JointState.MISSING, np.nan
    conf[4, 3] = 0.1
    xy[5, 7] += 50  # a jump of 70 px
    t = Tracks2D(np.arange(6), xy, np.where(state == 1, 0, conf), state, (320, 240), 30.0)
    bad = problems(t, low_confidence=0.4, jump_px=30.0)
    assert bad[2, 1] and bad[4, 3] and bad[5, 7] and bad.sum() == 3
    assert list(problem_starts(bad)) == [2, 4, 5]


def test_corrections_waiting_for_a_retracking_are_saved_and_shown_on_loading(
    tmp_path: Path,
) -> None:
    s = _session(tmp_path)
    seen: list[str] = []
    s.events.connect("corrections", lambda: seen.append("corrections"))
    s.mark_clean()
    hand, elbow = INDEX["l_hand"], INDEX["r_elbow"]
    s.set_waiting_corrections([(14, elbow, (50.0, 60.0)), (12, hand, None)])  # a fix, an undo
    assert seen == ["corrections"] and s.is_dirty  # the user's work: autosaved like any
    assert s.correction(12, hand) == (101.25, 77.5)  # not applied yet
    assert s.correction(14, elbow) is None
    assert s.saved_corrections() == {14: {elbow: (50.0, 60.0)}}
    path = tmp_path / "work.tbha"
    s.save(path)
    assert json.loads(path.read_text(encoding="utf-8"))["corrections"] == {
        "14": {"r_elbow": [50.0, 60.0]}
    }
    t, _ = Session.load(path, opener=_opener)
    assert t.corrections == {14: {elbow: (50.0, 60.0)}} and t.waiting_corrections == ()
    r = t.tracks.row_of(14)  # shown on its frame, as a correction made now is
    assert t.tracks.state[r, elbow] == JointState.CORRECTED
    assert tuple(t.tracks.xy[r, elbow]) == (50.0, 60.0)
    s.set_waiting_corrections([])
    assert s.saved_corrections() == s.corrections


def test_a_recovery_copy_holds_the_waiting_corrections(tmp_path: Path) -> None:
    s = _session(tmp_path)
    s.set_waiting_corrections([(15, INDEX["head"], (1.5, 2.5))])
    rec = write_recovery(s, tmp_path / "recovery")
    t, _ = Session.load(rec, opener=_opener)
    assert t.is_dirty and t.correction(15, INDEX["head"]) == (1.5, 2.5)
    assert t.correction(12, INDEX["l_hand"]) == (101.25, 77.5)
