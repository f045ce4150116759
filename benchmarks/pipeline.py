"""Benchmark of the whole pipeline on rendered clips whose truth is known.

    python benchmarks/pipeline.py [--clips walk,wave] [--frames N] [--no-cli]

For each clip it prints, measured in the same run:
- plain-decode fps of the clip (a bare cv2.VideoCapture loop) and tracking fps (ours and the
  paper's plain method) and their ratio to plain decoding; the same for a VP9 copy of the clip
  (the renderer's MPEG-4 Part 2 decodes faster per pixel than home video's codecs);
- 2D error against the rendered block centres: median, 95th percentile, share over 5 px,
  identity swaps (events and their lengths);
- 3D MPJPE in mm after one similarity alignment over the whole clip, ours and the paper's
  plain reconstruction (on our tracks), and the paper's method end to end;
- the BVH's own forward kinematics against the reconstructed points (max error, mm);
- total wall time of ``tbha run`` on the clip (a subprocess, as a user runs it).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from _clips import ROOT, Clip, bvh_data, rendered, room_up, vp9_copy

from tbha_core.bvh_write import build_bvh
from tbha_core.calibration import calibrate, focal_prior
from tbha_core.demo import demo_settings
from tbha_core.metrics import errors_2d, exported_points, mpjpe_mm
from tbha_core.motion_io import load_motion
from tbha_core.reconstruction import ReconstructOptions, reconstruct
from tbha_core.render import RenderSettings, procedural_motion, scale_proportions
from tbha_core.render.body import estimate_height
from tbha_core.suit import default_suit
from tbha_core.tracking import TrackerOptions, first_frame, track
from tbha_core.video import open_video


def frontal() -> RenderSettings:
    """The demo's frontal 1280x720 room shot, with its own noise seed."""
    return demo_settings(seed=3)


CLIPS: dict[str, Clip] = {
    "walk": Clip(
        "walk_frontal_720p",
        lambda: load_motion(bvh_data("walk.bvh"), start_s=0.25, fps=30.0),
        frontal(),
        "cmu walk.bvh from 0.25 s",
    ),
    "wave": Clip(
        "wave_frontal_720p",
        lambda: scale_proportions(
            procedural_motion("wave", height=1.70, duration=6.0, fps=30.0, seed=1),
            height=1.70,
            limb_scale={"arm": 1.06, "leg": 0.96},
        ),
        frontal(),
        "procedural wave 6 s, 1.70 m, arms x1.06, legs x0.96",
    ),
}


#: Paired decode/tracking runs per clip for the speed figure (this machine's speed wanders by
#: +-30 % from one process to the next; the median of nine pairs is steadier than of five).
SPEED_RUNS = 9


def plain_decode_fps(path: Path) -> float:
    cap = cv2.VideoCapture(str(path))
    n, t = 0, time.perf_counter()
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    return n / (time.perf_counter() - t)


def timed_track(path: Path, method: str):  # type: ignore[no-untyped-def]
    suit = default_suit()
    with open_video(path) as video:
        labels = first_frame(video, suit)
        t = time.perf_counter()
        tracks = track(video, suit, labels=labels, options=TrackerOptions(method=method))
        dt = time.perf_counter() - t
    return tracks, tracks.n_frames / dt


def reconstruct_mm(tracks, truth, method: str, height: float, path: Path) -> tuple[float, object]:  # type: ignore[no-untyped-def]
    prior = focal_prior(*tracks.image_size)
    cal = calibrate(tracks, height=height, prior=prior)
    up = room_up(path, tracks, cal.camera) if method == "robust" else {}
    options = ReconstructOptions(method=method, **up)  # type: ignore[arg-type]
    pts = reconstruct(tracks, cal.camera, height=height, options=options)
    return mpjpe_mm(pts.xyz, truth.joints3d[tracks.frames]), pts


def cli_seconds(path: Path) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-m", "tbha_core.cli", "run", str(path), "-o", f"{tmp}/out.bvh"],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        dt = time.perf_counter() - t
    if out.returncode != 0:
        return float("nan")
    return dt


def bench(clip: Clip, use_cli: bool) -> list[str]:
    path, truth = rendered(clip)
    # The user tells TBHA the actor's height; the benchmark tells it the rendered actor's.
    height = estimate_height(truth.joints3d)
    # Speed on a shared machine: plain decoding and our tracking of the same clip, one after
    # the other, SPEED_RUNS times; each pair's ratio, and their median.
    pairs = []
    for _ in range(SPEED_RUNS):
        dec_k = plain_decode_fps(path)
        ours, fps_k = timed_track(path, "robust")
        pairs.append((dec_k, fps_k))
    dec = float(np.median([d for d, _ in pairs]))
    fps_ours = float(np.median([f for _, f in pairs]))
    ratios = sorted(f / d for d, f in pairs)
    # The same frames as a real-world codec delivers them (see _clips.vp9_copy).
    vp9 = vp9_copy(path)
    vp9_pairs = []
    for _ in range(SPEED_RUNS):
        dec_k = plain_decode_fps(vp9)
        ours_vp9, fps_k = timed_track(vp9, "robust")
        vp9_pairs.append((dec_k, fps_k))
    vp9_ratios = sorted(f / d for d, f in vp9_pairs)
    paper, fps_paper = timed_track(path, "paper")
    vis = truth.visible[ours.frames] > 0.5
    e_ours = errors_2d(ours.xy, truth.blocks2d[ours.frames], vis)
    e_paper = errors_2d(paper.xy, truth.blocks2d[paper.frames], vis)
    mm_ours, pts = reconstruct_mm(ours, truth, "robust", height, path)
    mm_plain_on_ours, _ = reconstruct_mm(ours, truth, "paper", height, path)
    mm_paper, _ = reconstruct_mm(paper, truth, "paper", height, path)
    bvh = build_bvh(pts.xyz, pts.bone_lengths, pts.fps, units="m")
    fk_err = fk_error_mm(read_bvh_text(bvh), pts.xyz)
    lines = [
        f"== {clip.name}: {clip.source}; {ours.n_frames} frames "
        f"{ours.image_size[0]}x{ours.image_size[1]}",
        f"speed   plain decode {dec:7.1f} fps | tracking ours {fps_ours:7.1f} fps "
        f"({np.median(ratios):.2f}x decode, median of {len(ratios)} paired runs; "
        f"{ratios[0]:.2f}-{ratios[-1]:.2f}) | paper {fps_paper:6.1f} fps ({fps_paper / dec:.2f}x)",
        f"speed   VP9 copy: plain decode {np.median([d for d, _ in vp9_pairs]):7.1f} fps | "
        f"tracking ours {np.median([f for _, f in vp9_pairs]):7.1f} fps "
        f"({np.median(vp9_ratios):.2f}x decode; {vp9_ratios[0]:.2f}-{vp9_ratios[-1]:.2f}) | 2D "
        + fmt2d("", errors_2d(ours_vp9.xy, truth.blocks2d[ours_vp9.frames], vis)),
        "2D      " + fmt2d("ours ", e_ours) + " | " + fmt2d("paper", e_paper),
        f"3D      MPJPE ours {mm_ours:6.1f} mm | paper reconstruction on our tracks "
        f"{mm_plain_on_ours:6.1f} mm | paper end to end {mm_paper:6.1f} mm",
        f"BVH     FK vs reconstructed points: max {fk_err:.5f} mm",
    ]
    if use_cli:
        lines.append(f"tbha run total {cli_seconds(path):.1f} s")
    return lines


def fmt2d(name: str, e: dict) -> str:  # type: ignore[type-arg]
    return (
        f"{name} median {e['median_px']:.2f} px p95 {e['p95_px']:.2f} px "
        f">5px {100 * e['share_over_5px']:.1f}% swaps {e['swap_events']}"
        + (f" (longest {max(e['swap_lengths'])} fr)" if e["swap_lengths"] else "")
        + f" missing {e['missing']}"
    )


def read_bvh_text(bvh):  # type: ignore[no-untyped-def]
    from tbha_core.bvh import parse_bvh
    from tbha_core.bvh_write import format_bvh

    return parse_bvh(format_bvh(bvh))


def fk_error_mm(bvh, xyz: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    """Max distance (mm) between the reconstructed joints and the BVH's own kinematics."""
    ok = np.isfinite(xyz).all(axis=-1)
    return float(np.max(np.linalg.norm(exported_points(bvh, 1.0) - xyz, axis=-1)[ok]) * 1000.0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clips", default=",".join(CLIPS), help="comma-separated: " + ",".join(CLIPS))
    ap.add_argument("--no-cli", action="store_true", help="skip timing `tbha run`")
    args = ap.parse_args()
    for name in args.clips.split(","):
        for line in bench(CLIPS[name], not args.no_cli):
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
