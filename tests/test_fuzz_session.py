"""Fuzzing the session loader (``session_file.read_session_file``, ``Session.from_dict``,
``Session.load``, ``find_recovery``) and the session file's round trip.

Inputs: a session written by ``Session.save`` (tracks with missing, interpolated and corrected
joints, labels, a correction, a camera, 3D points and their confidence, settings), its
recovery copy and the committed files of tests/data/sessions (versions 1 and 2), mutated
as bytes and text and as JSON (see test_fuzz_common); arbitrary bytes. ``Session.load``
and ``Session.from_dict`` must give a session or raise :class:`SessionError` with one
line; ``find_recovery`` must skip what it cannot read. A session that is accepted can be
saved again (no NaN, nothing unwritable) and reads back the same. Generated sessions
(random clip size and length, labels, tracks of any states, corrections, settings, camera
and points with or without their confidence, or none) saved and loaded give the same
session exactly: JSON keeps every float's digits.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from session_builders import StandInVideo, filled_session
from test_fuzz_common import (
    Tally,
    fuzz,
    json_bytes,
    json_paths,
    mutated_bytes,
    mutated_json,
    tally_report,
)

from tbha_core.camera import Camera
from tbha_core.errors import SessionError
from tbha_core.points import Points3D
from tbha_core.session import Session, SessionSettings, VideoRef, find_recovery, write_recovery
from tbha_core.skeleton import JOINTS, N_JOINTS
from tbha_core.suit import default_suit
from tbha_core.tracking import TrackerOptions
from tbha_core.tracks import JointState, Tracks2D

COMMITTED = sorted((Path(__file__).parent / "data" / "sessions").glob("*.tbha"))
KEYWORDS = (
    "format",
    "tbha-session",
    "version",
    "tracks",
    "frames",
    "state",
    "tttt",
    "null",
    "true",
    *JOINTS[:4],
    "1",
    "2",
    "-1",
    "1e999",
)
N_MUTATED, N_JSON, N_BYTES, N_GENERATED = 1300, 1200, 200, 150
TALLY = Tally("session")
_report = tally_report(TALLY, N_MUTATED + 3 * N_JSON + N_BYTES + N_GENERATED)


def _session(folder: Path) -> Session:
    """A small session with every part filled in (6 frames, all drawn from one generator),
    its video (a name only) in ``folder``."""
    rng = np.random.default_rng(1)
    return filled_session(
        folder, 6, interpolated=(4, 2), corrected_frame=2, frame=4, video_bytes=b"",
        rngs=(rng, rng, rng),
    )  # fmt: skip


#: Where the fuzzed files and their video are (made by the seeds, then by the fixture).
FOLDER = Path(tempfile.gettempdir()) / f"tbha-fuzz-session-{os.getpid()}"


def _seeds() -> tuple[list[bytes], dict[str, Any]]:
    FOLDER.mkdir(exist_ok=True)
    try:
        s = _session(FOLDER)
        s.save(FOLDER / "seed.tbha")
        rec = write_recovery(s, FOLDER / "recovery")
        seeds = [p.read_bytes() for p in [FOLDER / "seed.tbha", rec, *COMMITTED]]
    finally:
        shutil.rmtree(FOLDER)
    return seeds, json.loads(seeds[0])


SEEDS, SEED_DOC = _seeds()
SEED_PATHS = json_paths(SEED_DOC)


@pytest.fixture(scope="module")
def workdir() -> Iterator[Path]:
    (FOLDER / "recovery").mkdir(parents=True)
    (FOLDER / "clip.mp4").write_bytes(b"a stand-in: the opener does not read it")
    yield FOLDER
    shutil.rmtree(FOLDER)


def _opener(path: Path) -> StandInVideo:
    return StandInVideo(path, 6)


def _comparable(doc: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in doc.items() if k not in ("saved", "app_version")}


def _check_session(s: Session, workdir: Path) -> None:
    """An accepted session can be saved again and reads back the same."""
    again = workdir / "again.tbha"
    s.save(again)
    v = s.video
    t, _ = Session.load(
        again, opener=lambda p: v and StandInVideo(p, v.n_frames, v.width, v.height, v.fps)
    )
    base = again.parent.resolve()
    assert _comparable(t.to_dict(base)) == _comparable(s.to_dict(base))


def _load(path: Path) -> Session | None:
    loaded = TALLY.run(
        "Session.load: mutated file", lambda: Session.load(path, opener=_opener), SessionError
    )
    return None if loaded is None else loaded[0]


@fuzz(N_MUTATED)
@given(mutated_bytes(SEEDS, KEYWORDS))
def test_mutated_files(workdir: Path, data: bytes) -> None:
    path = workdir / "mutated.tbha"
    path.write_bytes(data)
    session = _load(path)
    if session is not None:
        _check_session(session, workdir)


@fuzz(N_JSON)
@given(mutated_json(SEED_DOC, SEED_PATHS))
def test_mutated_documents(workdir: Path, doc: Any) -> None:
    s = TALLY.run(
        "Session.from_dict: mutated document",
        lambda: Session.from_dict(doc, base_dir=workdir),
        SessionError,
    )
    path = workdir / "mutated-doc.tbha"
    path.write_bytes(json_bytes(doc))
    loaded = _load(path)
    if s is not None and loaded is not None:
        a, b = _comparable(loaded.to_dict(workdir)), _comparable(s.to_dict(workdir))
        for doc_ in (a, b):  # loading takes the opened video's frame rate
            if doc_["video"] is not None:
                doc_["video"].pop("fps")
        assert a == b
        _check_session(s, workdir)
    # the same damage in a recovery copy: the start-up scan skips it or lists it, no more
    recovery = workdir / "recovery" / "copy.tbha"
    recovery.write_bytes(
        json_bytes(dict(doc, recovery={"session_path": None}) if isinstance(doc, dict) else doc)
    )
    found = TALLY.run(
        "find_recovery: mutated copy",
        lambda: list(find_recovery(workdir / "recovery")),
        SessionError,
    )
    assert found is not None and len(found) <= 1


@fuzz(N_BYTES)
@given(st.binary(max_size=300))
def test_arbitrary_bytes(workdir: Path, data: bytes) -> None:
    path = workdir / "bytes.tbha"
    path.write_bytes(data)
    _load(path)


# -- round trip -----------------------------------------------------------------------------------
@st.composite
def sessions(draw: st.DrawFn, folder: Path) -> Session:
    """A session with random content, its video in ``folder``; values from a generator
    hypothesis seeds (the structure is drawn by hypothesis, the values are not: drawing
    thousands of floats one by one would cost most of the test's time)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(1, 30))
    w, h = draw(st.integers(16, 4000)), draw(st.integers(16, 4000))
    s = Session(default_suit(), _settings(draw))
    s.set_video(VideoRef(folder / "clip.mp4", n, draw(st.floats(1.0, 240.0)), w, h))
    if draw(st.booleans()):
        labels = rng.uniform(0, w, (N_JOINTS, 2))
        labels[rng.random(N_JOINTS) < 0.2] = np.nan
        s.set_labels(labels)
    if draw(st.booleans()):
        first = draw(st.integers(0, n - 1))
        frames = np.arange(first, draw(st.integers(first + 1, n)))
        f = len(frames)
        state = rng.integers(0, 4, (f, N_JOINTS)).astype(np.uint8)
        xy = rng.uniform(-10, w + 10, (f, N_JOINTS, 2))
        xy[state == JointState.MISSING] = np.nan
        conf = np.where(state == JointState.MISSING, 0.0, rng.uniform(0, 1, (f, N_JOINTS)))
        s.set_tracks(Tracks2D(frames, xy, conf, state, (w, h), s.video.fps))
    for _ in range(draw(st.integers(0, 5))):
        frame, joint = draw(st.integers(0, n - 1)), draw(st.integers(0, N_JOINTS - 1))
        s.add_correction(frame, joint, tuple(rng.uniform(0, w, 2)))
    if s.tracks is not None and draw(st.booleans()):
        t = s.tracks
        rms = float(rng.uniform(0, 3)) if draw(st.booleans()) else float("nan")
        cam = Camera(
            f=float(rng.uniform(100, 5000)),
            cx=w / 2,
            cy=h / 2,
            R=Rotation.from_quat(rng.normal(size=4)).as_matrix(),
            t=rng.normal(size=3),
            width=w,
            height=h,
            method="prior",
            rms_px=rms,
        )
        xyz = rng.normal(size=(t.n_frames, N_JOINTS, 3))
        xyz[rng.random((t.n_frames, N_JOINTS)) < 0.1] = np.nan
        flags = rng.integers(0, 8, (t.n_frames, N_JOINTS)).astype(np.uint8)
        # the reconstruction's confidence, or none given (derived from the flags)
        conf = rng.uniform(0, 1, flags.shape) if draw(st.booleans()) else None
        pts = Points3D(
            t.frames,
            xyz,
            flags,
            rng.uniform(0, 0.5, N_JOINTS),
            cam,
            t.fps,
            {"rms": float(rng.uniform(0, 2)), "method": "robust"},
            conf,  # type: ignore[arg-type]
        )
        s.set_points(pts, cam)
    s.set_frame(draw(st.integers(0, n - 1)))
    return s


def _settings(draw: st.DrawFn) -> SessionSettings:
    maybe = st.none() | st.floats(0.1, 500.0)
    tracker = TrackerOptions(
        method=draw(st.sampled_from(["robust", "paper"])),
        window=draw(st.floats(0.5, 5.0)),
        fill_gaps=draw(st.integers(0, 30)),
        tolerance=draw(st.floats(0.2, 3.0)),
    )
    return SessionSettings(
        height=draw(st.floats(0.5, 2.8)),
        focal_mm=draw(maybe),
        sensor_mm=draw(maybe),
        hfov_deg=draw(maybe),
        calibration=draw(st.sampled_from(["auto", "tsai", "prior"])),
        tracker=tracker,
        units=draw(st.sampled_from(["cm", "m", "in"])),
        rotation_order=draw(st.permutations("XYZ").map("".join)),
    )


@fuzz(N_GENERATED)
@given(sessions(FOLDER))
def test_generated_sessions_round_trip(workdir: Path, s: Session) -> None:
    path = workdir / "work.tbha"
    s.save(path)
    v = s.video
    assert v is not None
    loaded = TALLY.run(
        "round trip: save -> load",
        lambda: Session.load(
            path, opener=lambda p: StandInVideo(p, v.n_frames, v.width, v.height, v.fps)
        ),
        SessionError,
    )
    assert loaded is not None
    t = loaded[0]
    assert not t.is_dirty and t.path == path
    assert _comparable(t.to_dict(workdir)) == _comparable(s.to_dict(workdir))
    assert t.settings == s.settings and t.suit == s.suit and t.frame == s.frame
    assert t.corrections == s.corrections and t.points_stale == s.points_stale
    for a, b in ((t.labels, s.labels), (t.tracks, s.tracks), (t.points, s.points)):
        assert (a is None) == (b is None)
    if s.labels is not None:
        np.testing.assert_array_equal(t.labels, s.labels)
    if s.tracks is not None:
        for name in ("frames", "xy", "confidence", "state"):
            np.testing.assert_array_equal(getattr(t.tracks, name), getattr(s.tracks, name))
    if s.points is not None:
        np.testing.assert_array_equal(t.points.xyz, s.points.xyz)
        np.testing.assert_array_equal(t.points.flags, s.points.flags)
        np.testing.assert_array_equal(t.points.confidence, s.points.confidence)
        assert t.camera.to_dict() == s.camera.to_dict()
