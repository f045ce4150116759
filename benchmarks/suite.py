"""Issue 5's benchmark suite: rendered clips across home-video conditions, ours vs the paper.

    python benchmarks/suite.py [--cases a,b,...] [--no-3d] [--frames N]

Each case changes one or two conditions from a frontal 1280x720 room shot (camera yaw and
pitch, dim flickering light, noise and low bitrate, a cluttered room with suit-like colours,
motion blur, a full turn, actors of other sizes and proportions, another suit palette,
640x480 to 1920x1080, boxing and hops from real captures). For each it prints the 2D error
(median, p95, share over 5 px, identity swaps and their longest run), 3D MPJPE after one
similarity alignment over the clip, and tracking speed against plain decoding of the same
clip (ours: the median ratio of paired runs) — for our method and, beside it, the paper's
plain method.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _clips import Clip, bvh_data, rendered, room_up
from pipeline import SPEED_RUNS, fmt2d, plain_decode_fps
from scipy.spatial.transform import Rotation

from tbha_core.calibration import calibrate, focal_prior
from tbha_core.demo import demo_settings
from tbha_core.metrics import errors_2d, known_share, mpjpe_mm
from tbha_core.motion import Motion
from tbha_core.motion_io import load_motion
from tbha_core.reconstruction import ReconstructOptions, reconstruct
from tbha_core.render import (
    BodySettings,
    CameraSettings,
    EffectsSettings,
    LightSettings,
    procedural_motion,
    scale_proportions,
)
from tbha_core.render.body import estimate_height
from tbha_core.skeleton import INDEX
from tbha_core.suit import Suit, default_suit
from tbha_core.tracking import TrackerOptions, first_frame, track
from tbha_core.video import open_video

BASE = demo_settings(seed=11)

#: A second palette (a user's own suit): other fabrics, other pairings.
ALT_SUIT = Suit(
    name="alt",
    colours={
        "red": (200, 30, 60),
        "yellow": (230, 215, 40),
        "green": (60, 180, 40),
        "blue": (40, 90, 220),
        "magenta": (190, 40, 190),
        "cyan": (30, 200, 170),
        "orange": (250, 130, 30),
        "purple": (110, 40, 160),
    },
    joints={
        "hip": "yellow",
        "chest": "red",
        "neck": "yellow",
        "head": "black",
        "r_shoulder": "cyan",
        "r_elbow": "green",
        "r_hand": "purple",
        "l_shoulder": "magenta",
        "l_elbow": "orange",
        "l_hand": "blue",
        "r_hip": "cyan",
        "r_knee": "green",
        "r_foot": "purple",
        "l_hip": "magenta",
        "l_knee": "orange",
        "l_foot": "blue",
    },
)


def facing_camera(m: Motion) -> Motion:
    """The motion turned about Y so the actor starts facing +Z, the renderer's camera (the
    suit's blocks are on the front; a user films the actor from the front)."""
    p = m.positions
    i = INDEX
    side = (p[0, i["l_shoulder"]] - p[0, i["r_shoulder"]]) + (p[0, i["l_hip"]] - p[0, i["r_hip"]])
    facing = np.cross(side, [0.0, 1.0, 0.0])
    yaw = np.arctan2(facing[0], facing[2])
    rot = Rotation.from_rotvec([0.0, -yaw, 0.0])
    centre = np.array([p[0, i["hip"], 0], 0.0, p[0, i["hip"], 2]])
    out = rot.apply((p - centre).reshape(-1, 3)).reshape(p.shape) + centre
    return Motion(out, m.fps, m.name)


def walk() -> object:
    return load_motion(bvh_data("walk.bvh"), start_s=0.25, fps=30.0)


def proc(name: str, height: float = 1.75, seed: int = 0, **scale: object):  # type: ignore[no-untyped-def]
    def make():  # type: ignore[no-untyped-def]
        m = procedural_motion(name, height=height, duration=5.0, fps=30.0, seed=seed)
        return scale_proportions(m, **scale) if scale else m

    return make


def cam(**kw: float) -> CameraSettings:
    base = dict(distance=4.0, height=1.2, pitch_deg=5.0, hfov_deg=62.0)
    base.update(kw)
    return CameraSettings.frontal(**base)  # type: ignore[arg-type]


CASES: dict[str, tuple[Clip, Suit | None]] = {
    "frontal-walk": (Clip("s-frontal-walk", walk, BASE, "cmu walk"), None),
    "frontal-jacks": (Clip("s-frontal-jacks", proc("jacks"), BASE, "jacks"), None),
    "yaw30-march": (
        Clip("s-yaw30", proc("march"), BASE.replace(camera=cam(yaw_deg=30)), "march y30"),
        None,
    ),
    "yaw60-wave": (
        Clip("s-yaw60", proc("wave"), BASE.replace(camera=cam(yaw_deg=60)), "wave y60"),
        None,
    ),
    "pitch20-squat": (
        Clip(
            "s-pitch20",
            proc("squat"),
            BASE.replace(camera=cam(pitch_deg=20, height=2.3)),
            "squat p20",
        ),
        None,
    ),
    "dim-flicker-punch": (
        Clip(
            "s-dim",
            proc("punch"),
            BASE.replace(light=LightSettings(exposure=0.55, flicker_amp=0.12, flicker_hz=2.0)),
            "punch dim flicker",
        ),
        None,
    ),
    "tungsten-wave": (
        Clip(
            "s-tungsten",
            proc("wave", seed=2),
            BASE.replace(light=LightSettings(colour_cast=(1.0, 0.82, 0.58))),
            "wave tungsten",
        ),
        None,
    ),
    "noise-jpeg-march": (
        Clip(
            "s-noise",
            proc("march", seed=3),
            BASE.replace(effects=EffectsSettings(noise_sigma=6.0, jpeg_quality=35)),
            "march noisy",
        ),
        None,
    ),
    "cluttered-jacks": (
        Clip(
            "s-clutter",
            proc("jacks", seed=4),
            BASE.replace(background="cluttered"),
            "jacks clutter",
        ),
        None,
    ),
    "blur-kick": (
        Clip(
            "s-blur", proc("kick"), BASE.replace(effects=EffectsSettings(shutter=0.5)), "kick blur"
        ),
        None,
    ),
    "turn360": (Clip("s-turn", proc("turn"), BASE, "turn 360"), None),
    "short-actor": (
        Clip(
            "s-short",
            proc("wave", height=1.55, seed=5, limb_scale={"arm": 0.92, "leg": 1.05}),
            BASE.replace(body=BodySettings(build=0.9)),
            "1.55 m",
        ),
        None,
    ),
    "tall-actor": (
        Clip(
            "s-tall",
            proc("march", height=1.95, seed=6, limb_scale={"arm": 1.08, "leg": 0.95}),
            BASE.replace(body=BodySettings(build=1.15), camera=cam(distance=4.6)),
            "1.95 m",
        ),
        None,
    ),
    "alt-palette": (Clip("s-alt", proc("jacks", seed=7), BASE, "jacks alt suit"), ALT_SUIT),
    "vga": (
        Clip("s-vga", proc("wave", seed=8), BASE.replace(width=640, height=480), "640x480"),
        None,
    ),
    "hd1080": (Clip("s-1080", walk, BASE.replace(width=1920, height=1080), "1080p walk"), None),
    "boxing": (
        Clip(
            "s-boxing",
            lambda: facing_camera(
                load_motion(bvh_data("Boxing_Toes.bvh"), start_s=2.0, duration_s=5.0, fps=30.0)
            ),
            BASE,
            "assimp boxing, turned to face the camera",
        ),
        None,
    ),
    "hops": (
        Clip(
            "s-hops",
            lambda: facing_camera(
                load_motion(bvh_data("01_01.bvh"), start_s=1.0, duration_s=5.0, fps=30.0)
            ),
            BASE.replace(camera=cam(distance=5.5)),
            "cmu 01_01 hops, turned to face the camera",
        ),
        None,
    ),
}


def run_case(name: str, do_3d: bool) -> dict[str, float]:
    clip, suit = CASES[name]
    suit = suit or default_suit()
    clip = Clip(clip.name, clip.motion, clip.settings, clip.source + f" suit={suit.name}")
    path, truth = rendered(clip, suit=suit)
    out: dict[str, float] = {}
    height = estimate_height(truth.joints3d)
    pairs: list[tuple[float, float]] = []
    for method in ("robust", "paper"):
        # ours: SPEED_RUNS paired runs (plain decoding, then tracking; this machine's speed
        # wanders by +-30 % between runs) and the median of their ratios; the paper's once
        for _ in range(SPEED_RUNS if method == "robust" else 1):
            dec_k = plain_decode_fps(path)
            with open_video(path) as video:
                labels = first_frame(video, suit)
                t = time.perf_counter()
                tracks = track(video, suit, labels=labels, options=TrackerOptions(method=method))
                pairs.append((dec_k, tracks.n_frames / (time.perf_counter() - t)))
        if method == "robust":
            dec = float(np.median([d for d, _ in pairs]))
            ratios = sorted(f / d for d, f in pairs)
            ratio, fps = float(np.median(ratios)), float(np.median([f for _, f in pairs]))
            spread = f", {ratios[0]:.2f}-{ratios[-1]:.2f} over {len(ratios)} runs"
            print(
                f"== {name}: {clip.source}, {truth.joints3d.shape[0]} frames, "
                f"plain decode {dec:.0f} fps"
            )
        else:
            fps = pairs[-1][1]
            ratio, spread = fps / pairs[-1][0], ""
        vis = truth.visible[tracks.frames] > 0.5
        e = errors_2d(tracks.xy, truth.blocks2d[tracks.frames], vis)
        line = f"  {method:6s} track {fps:6.0f} fps ({ratio:.2f}x{spread})  " + fmt2d("", e)
        if do_3d:
            try:
                cal = calibrate(tracks, height=height, prior=focal_prior(*tracks.image_size))
                up = room_up(path, tracks, cal.camera) if method == "robust" else {}
                pts = reconstruct(
                    tracks,
                    cal.camera,
                    height=height,
                    options=ReconstructOptions(method=method, **up),  # type: ignore[arg-type]
                )
                mm = mpjpe_mm(pts.xyz, truth.joints3d[tracks.frames])
                known = known_share(pts.xyz)
            except Exception as exc:  # a failure is a result here: print it, go on
                mm = known = float("nan")
                line += f"  3D failed: {exc}"
            line += f"  MPJPE {mm:6.1f} mm ({100 * known:3.0f}% known)"
            out[f"{method}_mm"] = mm
        out[f"{method}_median"] = e["median_px"]
        out[f"{method}_p95"] = e["p95_px"]
        out[f"{method}_ratio"] = ratio
        print(line, flush=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--no-3d", action="store_true")
    args = ap.parse_args()
    rows = [run_case(c, not args.no_3d) for c in args.cases.split(",")]
    for method in ("robust", "paper"):
        med = np.nanmedian([r[f"{method}_median"] for r in rows])
        p95 = np.nanmedian([r[f"{method}_p95"] for r in rows])
        line = f"suite {method:6s}: median of medians {med:.2f} px, median p95 {p95:.2f} px"
        if not args.no_3d:
            mm = [r[f"{method}_mm"] for r in rows]
            line += f", MPJPE mean {np.nanmean(mm):.1f} mm"
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
