"""A session written by one version is read by the next: the committed files of past schema
versions (tests/data/sessions) load with everything intact, and the migration chain of
``tbha_core.session_file`` runs in order, on reading only, never writing the file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tbha_core import session_file
from tbha_core.errors import SessionError
from tbha_core.points import FILLED_CONFIDENCE, PointFlag, point_confidence
from tbha_core.session import Session, read_session_file
from tbha_core.skeleton import INDEX, JOINTS, N_JOINTS
from tbha_core.suit import default_suit, suit_from_dict
from tbha_core.tracks import JointState

DATA = Path(__file__).parent / "data" / "sessions"
FILES = sorted(DATA.glob("*.tbha"))
V1 = DATA / "v1_demo_12frames.tbha"
V2 = DATA / "v2_demo_12frames.tbha"


class _Video:
    """A stand-in for the clip: the session checks its length and size, nothing else."""

    def __init__(self, path: Path, raw: dict[str, Any]) -> None:
        v = raw["video"]
        self.path, self.n_frames, self.fps = path, v["n_frames"], v["fps"]
        self.width, self.height = v["width"], v["height"]


def _load(path: Path) -> tuple[Session, dict[str, Any]]:
    raw = json.loads(path.read_text(encoding="utf-8"))
    session, _ = Session.load(path, opener=lambda p: _Video(p, raw))
    return session, raw


def _rows(rows: list[list[float | None]]) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in r] for r in rows], dtype=float)


@pytest.fixture
def video_beside(tmp_path: Path) -> Path:
    """A copy of the v1 file with a stand-in clip beside it, where its video path says."""
    (tmp_path / "clip.mp4").write_bytes(b"")
    copy = tmp_path / V1.name
    copy.write_bytes(V1.read_bytes())
    return copy


def test_the_committed_v1_file_loads_with_everything_intact(video_beside: Path) -> None:
    before = video_beside.read_bytes()
    s, raw = _load(video_beside)
    assert raw["version"] == 1 and not s.is_dirty and s.path == video_beside
    assert video_beside.read_bytes() == before  # reading never rewrites the file
    # what make_v1_session.py did, as the file records it
    v = s.video
    assert v is not None and (v.n_frames, v.width, v.height, v.fps) == (12, 640, 360, 30.0)
    assert v.path == video_beside.parent.resolve() / "clip.mp4"
    assert s.suit == default_suit() == suit_from_dict(raw["suit"])
    assert (s.start, s.end, s.frame) == (0, 12, 7)
    assert s.settings.height == 1.75 and s.settings.hfov_deg == 62.0
    assert s.settings.to_dict() == raw["settings"]
    # every number of every part, against the file read as plain JSON
    labels = np.array([raw["labels"][j] or [np.nan, np.nan] for j in JOINTS], dtype=float)
    np.testing.assert_array_equal(s.labels, labels)
    t = s.tracks
    assert t is not None and list(t.frames) == raw["tracks"]["frames"] == list(range(12))
    np.testing.assert_array_equal(t.xy[..., 0], _rows(raw["tracks"]["x"]))
    np.testing.assert_array_equal(t.xy[..., 1], _rows(raw["tracks"]["y"]))
    np.testing.assert_array_equal(t.confidence, np.array(raw["tracks"]["confidence"]))
    letters = {"t": JointState.TRACKED, "m": JointState.MISSING, "c": JointState.CORRECTED,
               "i": JointState.INTERPOLATED}  # fmt: skip
    states = np.array([[letters[ch] for ch in row] for row in raw["tracks"]["state"]])
    np.testing.assert_array_equal(t.state, states)
    assert (t.image_size, t.fps) == ((640, 360), 30.0)
    corrections = {int(f): {INDEX[j]: tuple(p) for j, p in row.items()}
                   for f, row in raw["corrections"].items()}  # fmt: skip
    assert s.corrections == corrections
    assert set(corrections) == {5, 9}
    assert set(corrections[5]) == {INDEX["l_hand"]} and set(corrections[9]) == {INDEX["r_foot"]}
    for frame, row in corrections.items():
        for j, p in row.items():
            assert t.state[frame, j] == JointState.CORRECTED and tuple(t.xy[frame, j]) == p
    assert np.sum(t.state == JointState.CORRECTED) == 2
    cam = s.camera
    assert cam is not None and cam.to_dict() == raw["camera"]
    p = s.points
    assert p is not None and list(p.frames) == raw["points"]["frames"]
    np.testing.assert_array_equal(p.xyz.reshape(p.n_frames, -1), _rows(raw["points"]["xyz"]))
    np.testing.assert_array_equal(p.flags, np.array(raw["points"]["flags"]))
    np.testing.assert_array_equal(p.bone_lengths, np.array(raw["points"]["bone_lengths"]))
    assert p.camera is cam and not s.points_stale
    assert p.xyz.shape == (12, N_JOINTS, 3) and np.isfinite(p.xyz).all()
    # version 1 kept no 3D confidence: the step to version 2 gives the one the
    # reconstruction had (the tracks' confidence, 0.3 where filled in, halved per doubt)
    flags = np.array(raw["points"]["flags"])
    track_conf = np.array(raw["tracks"]["confidence"])
    np.testing.assert_array_equal(
        p.confidence, point_confidence(flags, np.ones(flags.shape, bool), track_conf)
    )
    filled = (flags & PointFlag.MISSING) != 0
    doubts = ((flags & PointFlag.AMBIGUOUS) != 0).astype(int) + (
        (flags & PointFlag.BONE_ADJUSTED) != 0
    )
    assert filled[:2, INDEX["r_foot"]].all() and doubts.any()  # the file has all three kinds
    np.testing.assert_array_equal(p.confidence[filled], FILLED_CONFIDENCE * 0.5 ** doubts[filled])
    plain = ~filled & (doubts == 0)
    np.testing.assert_array_equal(p.confidence[plain], track_conf[plain])
    assert p.confidence.min() > 0  # every joint of the file is known
    flags_only = point_confidence(flags, np.ones(flags.shape, bool))
    assert not np.array_equal(p.confidence, flags_only)  # the tracks' confidence counted


def test_the_committed_v2_file_loads_its_confidence_as_written(tmp_path: Path) -> None:
    (tmp_path / "clip.mp4").write_bytes(b"")
    copy = tmp_path / V2.name
    copy.write_bytes(V2.read_bytes())
    s, raw = _load(copy)
    assert raw["version"] == 2 and s.points is not None
    conf = np.array(raw["points"]["confidence"])
    assert conf.shape == (12, N_JOINTS) and conf.min() < 1
    np.testing.assert_array_equal(s.points.confidence, conf)
    np.testing.assert_array_equal(s.points.flags, np.array(raw["points"]["flags"]))
    again = tmp_path / "again.tbha"
    s.save(again)
    assert json.loads(again.read_text(encoding="utf-8"))["points"] == raw["points"]


def test_a_v1_file_whose_3d_is_stale_gets_the_confidence_of_its_flags_alone() -> None:
    """Tracks changed after the 3D was built are not what it was built from: their
    confidence is not used (what version 1 showed, too, deriving it from the flags)."""
    raw = json.loads(V1.read_text(encoding="utf-8"))
    raw["points_stale"] = True
    s = Session.from_dict(raw)
    p = s.points
    assert p is not None and s.points_stale
    np.testing.assert_array_equal(
        p.confidence, point_confidence(p.flags, np.ones(p.flags.shape, bool))
    )
    assert set(np.unique(p.confidence)) <= {1.0, 0.5, 0.3, 0.15}


def test_a_v1_file_with_a_null_joint_has_confidence_0_there() -> None:
    raw = json.loads(V1.read_text(encoding="utf-8"))
    raw["points"]["xyz"][4][3 * INDEX["l_knee"] : 3 * INDEX["l_knee"] + 3] = [None] * 3
    p = Session.from_dict(raw).points
    assert p is not None and np.isnan(p.xyz[4, INDEX["l_knee"]]).all()
    assert p.confidence[4, INDEX["l_knee"]] == 0.0 and p.confidence[3, INDEX["l_knee"]] > 0


@pytest.mark.parametrize(
    "edit,message",
    [
        (
            lambda pts: pts.pop("confidence"),
            r"points: 'confidence' is missing; the file was edited",
        ),
        (
            lambda pts: pts["confidence"][2].__setitem__(5, 1.5),
            r"points: confidence must lie in 0\.\.1",
        ),
        (lambda pts: pts["confidence"].pop(), r"points: confidence must have 12 entries, got 11"),
    ],
)
def test_a_v2_file_with_damaged_confidence_is_one_clear_line(edit, message: str) -> None:  # type: ignore[no-untyped-def]
    raw = json.loads(V2.read_text(encoding="utf-8"))
    edit(raw["points"])
    with pytest.raises(SessionError, match=message) as e:
        Session.from_dict(raw, source="work.tbha")
    assert "\n" not in str(e.value) and str(e.value).startswith("work.tbha: ")


def test_saving_writes_the_current_version_and_reads_back_the_same(
    video_beside: Path,
) -> None:
    s, raw = _load(video_beside)
    again = video_beside.with_name("again.tbha")
    s.save(again)
    saved = json.loads(again.read_text(encoding="utf-8"))
    assert saved["version"] == session_file.SCHEMA_VERSION
    t, _ = _load(again)
    base = video_beside.parent
    keep = lambda d: {k: v for k, v in d.items() if k not in ("saved", "app_version")}  # noqa: E731
    assert keep(t.to_dict(base)) == keep(s.to_dict(base))
    # the same document again, with version 2's one addition: the 3D points' confidence
    assert saved["points"].pop("confidence") == s.points.confidence.tolist()
    assert keep(saved) == keep(dict(raw, version=2))


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_committed_file_loads(path: Path, tmp_path: Path) -> None:
    (tmp_path / "clip.mp4").write_bytes(b"")
    copy = tmp_path / path.name
    copy.write_bytes(path.read_bytes())
    s, raw = _load(copy)
    assert s.tracks is not None and s.tracks.n_frames == len(raw["tracks"]["frames"])
    assert s.saved_corrections() == s.corrections and s.corrections


def test_every_schema_version_has_its_file_and_its_migration() -> None:
    # raising SCHEMA_VERSION needs the step from the version before and a committed file
    # that version wrote (the current one's too, so the next version is tested on it)
    versions = {json.loads(p.read_text(encoding="utf-8"))["version"] for p in FILES}
    assert set(range(1, session_file.SCHEMA_VERSION + 1)) <= versions
    assert set(session_file.MIGRATIONS) == set(range(1, session_file.SCHEMA_VERSION))


# -- the chain ---------------------------------------------------------------------------------
@pytest.fixture
def version_4(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Pretend the schema is at version 4: the real step to version 2, then two steps that
    say when they ran: v3 moves the viewed frame into "view": {"frame", "zoom"}, v4 renames
    nothing but stamps a key."""
    ran: list[int] = []
    real_step = session_file.MIGRATIONS[1]

    def to_2(d: dict[str, Any]) -> dict[str, Any]:
        ran.append(1)
        return real_step(d)

    def to_3(d: dict[str, Any]) -> dict[str, Any]:
        ran.append(2)
        assert d["version"] == 2 and "confidence" in d["points"]  # after the first step
        d["view"] = {"frame": d["view"]["frame"], "zoom": 1.0}
        return d

    def to_4(d: dict[str, Any]) -> dict[str, Any]:
        ran.append(3)
        assert d["version"] == 3 and d["view"]["zoom"] == 1.0
        d["migrated"] = True
        return d

    monkeypatch.setattr(session_file, "SCHEMA_VERSION", 4)
    monkeypatch.setattr(session_file, "MIGRATIONS", {1: to_2, 2: to_3, 3: to_4})
    return ran


def test_the_chain_runs_in_order_on_reading_and_the_file_is_rewritten_only_on_save(
    video_beside: Path, version_4: list[int]
) -> None:
    before = video_beside.read_bytes()
    doc = read_session_file(video_beside)
    assert version_4 == [1, 2, 3] and doc["version"] == 4 and doc["migrated"] is True
    assert doc["view"] == {"frame": 7, "zoom": 1.0}
    s, raw = _load(video_beside)
    assert video_beside.read_bytes() == before and raw["version"] == 1
    assert s.frame == 7 and s.tracks is not None and len(s.corrections) == 2
    again = video_beside.with_name("again.tbha")
    s.save(again)
    assert json.loads(again.read_text(encoding="utf-8"))["version"] == 4
    del version_4[:]
    read_session_file(again)
    assert version_4 == []  # a current file is not migrated


def test_from_dict_migrates_a_copy(version_4: list[int]) -> None:
    raw = json.loads(V1.read_text(encoding="utf-8"))
    original = json.dumps(raw, sort_keys=True)
    s = Session.from_dict(raw)
    assert version_4 == [1, 2, 3] and s.frame == 7
    assert json.dumps(raw, sort_keys=True) == original  # the caller's dict is untouched


def test_a_missing_or_failing_step_is_one_clear_line(
    monkeypatch: pytest.MonkeyPatch, video_beside: Path
) -> None:
    monkeypatch.setattr(session_file, "MIGRATIONS", {})
    with pytest.raises(SessionError, match=r"cannot read session version 1 \(no update") as e:
        read_session_file(video_beside)
    assert "\n" not in str(e.value)

    def broken(d: dict[str, Any]) -> dict[str, Any]:
        return d["no such part"]  # type: ignore[no-any-return]

    monkeypatch.setattr(session_file, "MIGRATIONS", {1: broken})
    with pytest.raises(SessionError, match=r"cannot update it from session version 1: 'no such"):
        read_session_file(video_beside)


def test_a_newer_file_says_to_update(video_beside: Path) -> None:
    doc = json.loads(video_beside.read_text(encoding="utf-8"))
    doc.update(version=session_file.SCHEMA_VERSION + 1, app_version="9.9")
    video_beside.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(SessionError, match=r"written by a newer TBHA \(9\.9, .*update TBHA"):
        read_session_file(video_beside)
