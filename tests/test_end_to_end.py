"""End to end: render a suit clip from real CMU motion (and a procedural one), run ``tbha run``
on it as a user would, and compare every output with the renderer's truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tbha_core.bvh import read_bvh
from tbha_core.cli import main
from tbha_core.demo import demo_settings
from tbha_core.metrics import errors_2d, exported_points, mpjpe_mm
from tbha_core.motion_io import load_motion
from tbha_core.points import read_points_csv
from tbha_core.render import procedural_motion, render_clip
from tbha_core.render.body import estimate_height
from tbha_core.tracks import JointState, read_tracks_csv

DATA = Path(__file__).parent / "data" / "bvh"

SETTINGS = demo_settings(seed=5)


def _clip(tmp_path_factory: pytest.TempPathFactory, name: str, motion) -> tuple[Path, object]:  # type: ignore[no-untyped-def]
    folder = tmp_path_factory.mktemp(name)
    video = folder / f"{name}.mp4"
    truth = render_clip(motion, video, SETTINGS)
    return video, truth


@pytest.fixture(scope="module")
def walk_clip(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    motion = load_motion(DATA / "walk.bvh", start_s=0.25, duration_s=2.5, fps=30.0)
    return _clip(tmp_path_factory, "walk", motion)


@pytest.fixture(scope="module")
def jacks_clip(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    return _clip(tmp_path_factory, "jacks", procedural_motion("jacks", height=1.72, duration=2.5))


def _run(video: Path, truth, tmp: Path) -> tuple[Path, Path, Path]:  # type: ignore[no-untyped-def]
    out, tracks, points = tmp / "out.bvh", tmp / "tracks.csv", tmp / "points.csv"
    height = f"{estimate_height(truth.joints3d):.3f}"
    code = main(
        [
            "run",
            str(video),
            "-o",
            str(out),
            "--tracks",
            str(tracks),
            "--points3d",
            str(points),
            "--height",
            height,
        ]
    )
    assert code == 0
    return out, tracks, points


def _check(video: Path, truth, tmp: Path, max_mpjpe_mm: float) -> None:  # type: ignore[no-untyped-def]
    out, tracks_csv, points_csv = _run(video, truth, tmp)
    tracks = read_tracks_csv(tracks_csv)
    n = truth.joints3d.shape[0]
    assert tracks.n_frames == n and np.array_equal(tracks.frames, np.arange(n))
    # 2D: the tracker finds the blocks where the renderer put them, with no identity swap.
    vis = truth.visible > 0.5
    e = errors_2d(tracks.xy, truth.blocks2d, vis)
    assert e["median_px"] <= 1.5, e
    assert e["swap_events"] == 0, e["swaps"]
    assert np.all(np.isnan(tracks.xy[tracks.state == JointState.MISSING]))
    # 3D: the reconstruction is close to the motion that was rendered.
    frames, xyz = read_points_csv(points_csv)
    assert np.array_equal(frames, tracks.frames)
    mm = mpjpe_mm(xyz, truth.joints3d)
    assert mm <= max_mpjpe_mm, f"MPJPE {mm:.1f} mm"
    # BVH: its own forward kinematics reproduce the reconstructed points.
    bvh = read_bvh(out)
    assert bvh.motion.shape[0] == n
    assert abs(bvh.frame_time - 1 / 30) < 1e-6
    fk = exported_points(bvh, 0.01)  # the file's own kinematics, cm -> m
    ok = np.isfinite(xyz).all(axis=-1)
    assert np.max(np.linalg.norm(fk - xyz, axis=-1)[ok]) < 1e-5  # 0.01 mm


@pytest.mark.slow
def test_cmu_walk_end_to_end(walk_clip, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _check(*walk_clip, tmp_path, max_mpjpe_mm=MAX_MM_WALK)


@pytest.mark.slow
def test_procedural_jacks_end_to_end(jacks_clip, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    _check(*jacks_clip, tmp_path, max_mpjpe_mm=MAX_MM_JACKS)


def test_a_failed_run_leaves_the_earlier_bvh_intact(walk_clip, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    video, _ = walk_clip
    out = tmp_path / "keep.bvh"
    out.write_text("earlier result")
    # --start past the end of the clip: the run fails before anything is written
    code = main(["run", str(video), "-o", str(out), "--start", "100000"])
    assert code != 0
    assert out.read_text() == "earlier result"


def test_run_measures_the_cameras_pitch_from_the_room_or_takes_it_given(
    jacks_clip, tmp_path: Path, capsys
) -> None:  # type: ignore[no-untyped-def]
    video, truth = jacks_clip
    height = f"{estimate_height(truth.joints3d):.3f}"
    points = tmp_path / "p.csv"
    base = ["run", str(video), "-o", str(tmp_path / "o.bvh"), "--height", height]
    assert main([*base, "--points3d", str(points)]) == 0
    measured = [ln for ln in capsys.readouterr().out.splitlines() if "camera pitch" in ln]
    # the demo's camera looks 5° down; the focal prior is 5 % short of the renderer's lens
    assert len(measured) == 1 and "vertical lines in the room" in measured[0], measured
    value = float(measured[0].split("camera pitch ")[1].split("°")[0])
    assert 4.0 <= value <= 5.5
    assert main([*base, "--pitch", "12"]) == 0
    assert "camera pitch 12.0° down (given)" in capsys.readouterr().out
    with pytest.raises(SystemExit) as stop:
        main([*base, "--pitch", "95"])
    err = capsys.readouterr().err.strip().splitlines()
    assert stop.value.code == 2 and len(err) == 1
    assert "--pitch" in err[0] and "-60 to 80" in err[0], err


#: Measured in benchmarks/pipeline.py; the limit leaves room for run-to-run variation.
MAX_MM_WALK = 60.0
MAX_MM_JACKS = 60.0
