"""Crash safety, for real: the application in a child process (crash_driver.py, offscreen)
is worked in with the mouse and keyboard, killed with SIGKILL while it tracks, started
again, and must offer the work back with every correction it had autosaved.

What the kill test proves: the window autosaves a recovery copy 0.3 s after every label
edit and correction (and every 30 s, and when a tracking run ends) — including a correction
made *while tracking runs*, which waits for the tracking to end before it is applied; a
SIGKILL at any moment after that autosave loses none of it: the next start finds the copy,
asks, and opens the labels, the corrections (shown as corrected on their frame) and the
frames tracked by then. So at most the last 0.3 s of edits can be lost. It does not prove
that a kill *during* the write of the copy keeps the previous copy (the write is atomic, see
the second test, but the kill is not timed to land inside it).

Every file the program writes goes through ``tbha_core.atomic`` (BVH, TRACKS.csv,
POINTS.csv, session, recovery copy, suit profile, render truth, the demo's stamp) or, for
the settings, QSettings (QSaveFile: also write-then-rename). The second test writes each of
them over an existing file in a process whose file size limit (RLIMIT_FSIZE, a full disk as
the kernel sees it) stops the write half-way: the old file must be left whole and no
temporary file left behind; the renderer's video too (written under a temporary name with
its extension, checked to read back with every frame, then renamed).

Cost: about 15 s (two starts of the application, 1.5 s of user actions, tracking up to the
kill; the clip of 3000 small frames is written in about 2 s).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import cv2
import pytest
from guitest import H, W
from synthetic2d import draw, moving_positions

from tbha_core.skeleton import INDEX
from tbha_core.tracks import JointState

DRIVER = Path(__file__).with_name("crash_driver.py")
N_FRAMES = 3000  # long enough that tracking (~400 frames/s here) outlasts the edits


@pytest.fixture(scope="module")
def long_clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3000 frames of the test suit walking back and forth (150 frames drawn, then replayed
    forwards and backwards, so the motion is continuous)."""
    truth = moving_positions(150, W, H)
    frames = [draw(p, W, H, block=9.0) for p in truth]
    cycle = list(range(150)) + list(range(148, 0, -1))
    path = tmp_path_factory.mktemp("crash") / "long walk.mp4"  # a space in the name too
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (W, H))
    for i in range(N_FRAMES):
        writer.write(frames[cycle[i % len(cycle)]])
    writer.release()
    return path


def _env(home: Path) -> dict[str, str]:
    env = dict(os.environ, HOME=str(home), XDG_DATA_HOME=str(home / "data"),
               XDG_CONFIG_HOME=str(home / "config"), QT_QPA_PLATFORM="offscreen")  # fmt: skip
    env.pop("DISPLAY", None)
    return env


def _events(status: Path) -> list[dict[str, Any]]:
    if not status.exists():
        return []
    return [json.loads(line) for line in status.read_text(encoding="utf-8").splitlines()]


def _wait_for(proc: subprocess.Popen[bytes], status: Path, event: str, timeout: float,
              log: Path) -> list[dict[str, Any]]:  # fmt: skip
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        events = _events(status)
        if any(e["event"] == event for e in events):
            return events
        bad = [e for e in events if e["event"] in ("timeout", "driver error")]
        if bad or proc.poll() is not None:
            proc.kill()
            raise AssertionError(f"the application stopped before {event!r}: {bad or events}"
                                 f"\n{log.read_text(errors='replace')[-3000:]}")  # fmt: skip
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"no {event!r} in {timeout} s: {_events(status)}")


def test_killed_while_tracking_it_recovers_every_autosaved_correction(
    long_clip: Path, tmp_path: Path
) -> None:
    home = tmp_path / "home"
    env = _env(home)
    status, log = tmp_path / "work.jsonl", tmp_path / "work.log"
    with log.open("wb") as out:
        proc = subprocess.Popen([sys.executable, str(DRIVER), "work", str(long_clip), str(status)],
                                env=env, stdout=out, stderr=subprocess.STDOUT)  # fmt: skip
        events = _wait_for(proc, status, "ready", 180, log)
        os.kill(proc.pid, signal.SIGKILL)  # mid-tracking: no close, no cleanup
        assert proc.wait(30) == -signal.SIGKILL
    done = {e["event"]: e for e in events}
    ready = done["ready"]
    assert done["corrected while tracking"]["tracking"], "tracking ended before the correction"
    assert ready["tracking"], "the correction made while tracking was not autosaved until it ended"
    assert 60 <= ready["tracked"] < N_FRAMES  # killed mid-tracking, with frames tracked
    recovery = list((home / "data" / "TBHA" / "TBHA" / "recovery").glob("*.tbha"))
    assert len(recovery) == 1
    assert not [p for p in recovery[0].parent.iterdir() if p.suffix == ".tmp"]

    status2, log2 = tmp_path / "recover.jsonl", tmp_path / "recover.log"
    with log2.open("wb") as out:
        run = subprocess.run([sys.executable, str(DRIVER), "recover", str(status2)], env=env,
                             stdout=out, stderr=subprocess.STDOUT, timeout=180)  # fmt: skip
    after = {e["event"]: e for e in _events(status2)}
    assert run.returncode == 0 and "recovered" in after, log2.read_text(errors="replace")[-3000:]
    assert after["offered"]["text"] == f"Recover unsaved work on {long_clip.name}?"
    got = after["recovered"]
    assert got["n_frames"] == N_FRAMES and got["dirty"] and got["modified"]
    # the labels as the user left them: l_hand moved 3 px, then the purple pair swapped
    moved, swapped = done["label moved"]["labels"], done["labels swapped"]["labels"]
    assert swapped[INDEX["l_foot"]] == moved[INDEX["l_hand"]]  # the swap carried the move
    assert got["labels"] == swapped
    # the correction made while tracking ran, waiting to be applied when it was killed
    fix = done["corrected while tracking"]
    assert fix["xy"] is not None
    assert got["corrections"] == {"20": {"r_elbow": fix["xy"]}}
    assert got["states"] == {"20:r_elbow": int(JointState.CORRECTED)}
    # and the frames tracked by the last autosave (at least those before the correction)
    assert 60 <= got["tracked"] <= ready["tracked"]


# -- atomic writes --------------------------------------------------------------------------------
#: Each writer of the program, run over an existing file in a child process whose file size
#: limit is 64 bytes (so every write of a real result fails half-way, as on a full disk).
WRITERS = r"""
import json, resource, signal, sys
from dataclasses import replace
from pathlib import Path
import numpy as np
from PySide6.QtCore import QSettings
from tbha_core.bvh_write import write_bvh
from tbha_core.camera import Camera
from tbha_core.demo import demo_motion_path, demo_settings
from tbha_core.motion_io import load_motion
from tbha_core.points import Points3D, write_points_csv
from tbha_core.render import render_clip
from tbha_core.render.truth import GroundTruth, save_truth
from tbha_core.session import Session, VideoRef, recovery_name, write_recovery
from tbha_core.skeleton import BONES, prior_bone_lengths
from tbha_core.suit import default_suit, save_suit
from tbha_core.tracks import Tracks2D, write_tracks_csv

root = Path(sys.argv[1])
lengths = prior_bone_lengths(1.75)
poses = np.zeros((5, 16, 3))
for a, b in BONES:
    poses[:, b] = poses[:, a] + np.array([0.0, -1.0, 0.0]) * lengths[b]
session = Session()
session.set_video(VideoRef(root / "clip.mp4", 10, 30.0, 320, 240))
motion = load_motion(demo_motion_path(), duration_s=0.2)
z = np.zeros((5, 16, 2))
truth = GroundTruth(Camera(f=500.0, cx=160.0, cy=120.0), 30.0, np.zeros((5, 16, 3)), z,
                    np.zeros((5, 16, 3)), z, np.ones((5, 16)), np.ones((5, 16)), "{}")


def ini(path):
    s = QSettings(str(path), QSettings.Format.IniFormat)
    for k in range(100):
        s.setValue(f"recent/{k}", "a recent file " * 5)
    s.sync()
    if s.status() != QSettings.Status.NoError:
        raise OSError(f"QSettings: {s.status()}")


WRITE = {
    "BVH (write_bvh)": ("out.bvh", lambda p: write_bvh(p, poses, lengths, 30.0)),
    "TRACKS.csv": ("tracks.csv", lambda p: write_tracks_csv(Tracks2D(
        np.arange(5), np.ones((5, 16, 2)), np.ones((5, 16)), np.zeros((5, 16), np.uint8)), p)),
    "POINTS.csv": ("points.csv", lambda p: write_points_csv(Points3D(
        np.arange(5), np.ones((5, 16, 3)), np.zeros((5, 16), np.uint8), lengths), p)),
    "session (.tbha)": ("work.tbha", session.save),
    "recovery copy": (recovery_name(session), lambda p: write_recovery(session, p.parent)),
    "suit profile": ("suit.json", lambda p: save_suit(default_suit(), p)),
    "render truth (.truth.npz)": ("clip.truth.npz", lambda p: save_truth(truth, p)),
    "settings (QSettings)": ("settings.ini", ini),
    "rendered video": ("clip.mp4", lambda p: render_clip(
        motion, p, replace(demo_settings(), width=320, height=180))),
}
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails (EFBIG)
result = {}
for name, (filename, write) in WRITE.items():
    folder = root / str(len(result))
    folder.mkdir()
    target = folder / filename
    old = b"an earlier result, complete " * 2  # 56 bytes: below the limit
    target.write_bytes(old)
    resource.setrlimit(resource.RLIMIT_FSIZE, (64, resource.RLIM_INFINITY))
    try:
        write(target)
        outcome = "no error"
    except Exception as exc:
        outcome = f"{type(exc).__name__}: {exc}"
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (resource.RLIM_INFINITY,) * 2)
    result[name] = {"outcome": outcome, "intact": target.exists() and target.read_bytes() == old,
                    "files": sorted(p.name for p in folder.iterdir())}
print(json.dumps(result))
"""
KINDS = [
    "BVH (write_bvh)", "TRACKS.csv", "POINTS.csv", "session (.tbha)", "recovery copy",
    "suit profile", "render truth (.truth.npz)", "settings (QSettings)", "rendered video",
]  # fmt: skip


@pytest.fixture(scope="module")
def interrupted_writes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    folder = tmp_path_factory.mktemp("atomic")
    run = subprocess.run([sys.executable, "-c", WRITERS, str(folder)], capture_output=True,
                         text=True, timeout=120, env=_env(folder))  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("kind", KINDS)
def test_a_write_cut_short_leaves_the_old_file_whole(
    interrupted_writes: dict[str, Any], kind: str
) -> None:
    got = interrupted_writes[kind]
    assert got["outcome"] != "no error", got  # the limit did stop the write
    assert got["intact"], f"{kind}: the earlier file was damaged ({got['outcome']})"
    assert len(got["files"]) == 1, f"{kind}: left behind {got['files']}"  # no temporary file
