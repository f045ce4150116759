"""``tbha run --session``: a session saved by the GUI (its video, suit, range, start-frame labels,
corrections and settings) run from the command line, for scripts and batches."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from tbha_core.cli import main
from tbha_core.demo import demo_settings
from tbha_core.render import procedural_motion, render_clip
from tbha_core.render.body import estimate_height
from tbha_core.session import Session, SessionSettings, VideoRef
from tbha_core.skeleton import INDEX
from tbha_core.tracks import JointState, read_tracks_csv
from tbha_core.video import open_video

FIX_FRAME, FIX_JOINT = 12, INDEX["r_hand"]


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """A rendered 1.5 s clip and a session of it: labels from the truth, one correction 3 px
    off the truth on frame 12, the actor's height, frames 0-29 of 45."""
    folder = tmp_path_factory.mktemp("session")
    video = folder / "jacks.mp4"
    truth = render_clip(procedural_motion("jacks", duration=1.5), video, demo_settings(seed=3))
    s = Session(settings=SessionSettings(height=round(estimate_height(truth.joints3d), 3)))
    with open_video(video) as v:
        s.set_video(VideoRef.of(v))
    s.set_range(0, 30)
    labels = truth.blocks2d[0].copy()
    labels[truth.visible[0] < 0.5] = np.nan
    s.set_labels(labels)
    fix = truth.blocks2d[FIX_FRAME, FIX_JOINT] + (3.0, 0.0)
    s.set_correction(FIX_FRAME, FIX_JOINT, (float(fix[0]), float(fix[1])))
    path = folder / "jacks.tbha"
    s.save(path)
    return path, video, fix


def test_a_session_runs_with_its_labels_range_and_corrections(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path, _, fix = saved
    out, csv = tmp_path / "out.bvh", tmp_path / "tracks.csv"
    assert main(["run", "--session", str(path), "-o", str(out), "--tracks", str(csv)]) == 0
    tracks = read_tracks_csv(csv)
    assert list(tracks.frames) == list(range(30))  # the session's range, not the clip's 45
    r = tracks.row_of(FIX_FRAME)
    assert tracks.state[r, FIX_JOINT] == JointState.CORRECTED
    assert np.allclose(tracks.xy[r, FIX_JOINT], fix, atol=1e-3)
    assert out.read_text().startswith("HIERARCHY")


def test_options_given_override_the_session(saved, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path, _, _ = saved
    csv = tmp_path / "tracks.csv"
    args = ["run", "--session", str(path), "-o", str(tmp_path / "o.bvh"), "--tracks", str(csv)]
    assert main(args + ["--end", "20"]) == 0
    assert read_tracks_csv(csv).n_frames == 20


def test_a_moved_video_is_one_line_then_given(saved, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path, video, _ = saved
    moved_session = tmp_path / "s.tbha"
    shutil.copy(path, moved_session)
    # the session refers to its video relative to itself: from here it is not found
    out = tmp_path / "o.bvh"
    assert main(["run", "--session", str(moved_session), "-o", str(out)]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing" in err[0] and "tbha run VIDEO --session" in err[0], err
    assert not out.exists()
    assert main(["run", str(video), "--session", str(moved_session), "-o", str(out)]) == 0
    assert out.exists()


def test_neither_video_nor_session_is_one_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["run", "-o", str(tmp_path / "o.bvh")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--session" in err[0], err


def test_a_session_given_as_the_video_says_to_use_session(saved, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path, _, _ = saved
    assert main(["run", str(path), "-o", str(tmp_path / "o.bvh")]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a TBHA session" in err[0] and "--session" in err[0], err
