"""``tbha render``: the synthetic suit-video renderer on the command line.

    tbha render MOTION.bvh OUT.mp4 [--size 1280x720] [--fps 30] [--start S] [--duration S]
                [--distance M] [--camera-height M] [--yaw DEG] [--pitch DEG] [--hfov DEG]
                [--background plain|room|cluttered] [--noise SIGMA] [--blur SIGMA]
                [--shutter F] [--cast R,G,B] [--flicker AMP] [--jpeg Q] [--actor-height M]
                [--suit SUIT.json] [--seed N]

Writes the video and, beside it, ``OUT.mp4.truth.npz`` with the ground truth (camera, 3D
joint centres, block centres and their projections, visibility). Both are rendered under
temporary names and renamed when complete, so a failed or interrupted render leaves an
earlier ``OUT.mp4`` as it was.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tbha_core.errors import InputError
from tbha_core.progress import Progress

#: The container and codec pairs OpenCV's FFmpeg writer is proven to write (tests/test_video).
CODECS: dict[str, tuple[str, ...]] = {
    ".mp4": ("mp4v",),
    ".mov": ("mp4v",),
    ".avi": ("MJPG", "XVID"),
    ".webm": ("VP90", "VP80"),
    ".mkv": ("FFV1",),
}


def check_codec(output: Path, codec: str) -> None:
    """An :class:`InputError` now for a pair the writer would refuse (its own complaint goes
    straight to the terminal, so it must not be asked)."""
    allowed = CODECS.get(output.suffix.lower())
    if allowed is None or codec not in allowed:
        pairs = "; ".join(f"{', '.join(c)} in {s}" for s, c in CODECS.items())
        raise InputError(f"cannot write codec {codec!r} to {output.name}: use {pairs}")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 1280x720, got {text!r}") from None
    return w, h


def _triple(text: str) -> tuple[float, float, float]:
    try:
        a, b, c = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected three numbers R,G,B, got {text!r}") from None
    return a, b, c


def add_render_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--size", type=_size, default=(1280, 720), help="WIDTHxHEIGHT (1280x720)")
    p.add_argument("--fps", type=float, help="frame rate (default: 30)")
    p.add_argument("--start", type=float, help="start time in the motion, seconds")
    p.add_argument("--duration", type=float, help="length in seconds (default: all)")
    p.add_argument("--distance", type=float, default=3.5, help="camera distance, m (3.5)")
    p.add_argument("--camera-height", type=float, default=1.3, help="lens height, m (1.3)")
    p.add_argument("--yaw", type=float, default=0.0, help="camera yaw from frontal, degrees")
    p.add_argument("--pitch", type=float, default=8.0, help="camera pitch down, degrees (8)")
    p.add_argument("--hfov", type=float, default=60.0, help="horizontal field of view (60)")
    p.add_argument("--background", choices=("plain", "room", "cluttered"), default="room")
    p.add_argument("--noise", type=float, default=2.0, help="sensor noise sigma, 0..255 (2)")
    p.add_argument("--blur", type=float, default=0.7, help="optical blur sigma, px (0.7)")
    p.add_argument("--shutter", type=float, default=0.0, help="motion blur: shutter fraction")
    p.add_argument("--cast", type=_triple, help="light colour gains R,G,B (tungsten 1,0.85,0.6)")
    p.add_argument("--flicker", type=float, default=0.0, help="brightness flicker amplitude")
    p.add_argument("--jpeg", type=int, help="JPEG quality pre-pass (low bitrate look)")
    p.add_argument("--codec", default="mp4v", help="FourCC: mp4v (.mp4), MJPG (.avi), VP90")
    p.add_argument("--actor-height", type=float, help="rescale the actor to this height, m")
    p.add_argument("--suit", type=Path, help="suit profile JSON (default suit)")
    p.add_argument("--seed", type=int, default=0, help="random seed (0)")


def settings_from_args(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from tbha_core.render import (
        BodySettings,
        CameraSettings,
        EffectsSettings,
        LightSettings,
        RenderSettings,
    )

    w, h = args.size
    try:
        light = LightSettings(
            colour_cast=args.cast or (1.0, 1.0, 1.0),
            flicker_amp=args.flicker,
            flicker_hz=1.7 if args.flicker else 0.0,
        )
        return RenderSettings(
            width=w,
            height=h,
            fps=args.fps or 30.0,
            camera=CameraSettings.frontal(
                distance=args.distance,
                height=args.camera_height,
                yaw_deg=args.yaw,
                pitch_deg=args.pitch,
                hfov_deg=args.hfov,
            ),
            background=args.background,
            light=light,
            effects=EffectsSettings(
                noise_sigma=args.noise,
                blur_sigma=args.blur,
                shutter=args.shutter,
                codec=args.codec,
                jpeg_quality=args.jpeg,
            ),
            body=BodySettings(height=args.actor_height),
            seed=args.seed,
        )
    except ValueError as exc:
        raise InputError(f"render settings: {exc}") from None


def run_render(args: argparse.Namespace, progress: Progress | None = None) -> list[str]:
    from tbha_core.atomic import check_writable
    from tbha_core.motion_io import load_motion
    from tbha_core.render import render_clip, scale_proportions
    from tbha_core.suit import default_suit, load_suit

    out = Path(args.output)
    check_codec(out, args.codec)
    check_writable(out)
    settings = settings_from_args(args)
    motion = load_motion(
        args.motion, start_s=args.start, duration_s=args.duration, fps=settings.fps
    )
    if args.actor_height:
        motion = scale_proportions(motion, height=args.actor_height)
    suit = load_suit(args.suit) if args.suit else default_suit()
    # render_clip writes under a temporary name and renames only a complete, readable clip.
    truth = render_clip(motion, out, settings, suit=suit, progress=progress)
    return [
        f"rendered {truth.joints3d.shape[0]} frames of {motion.name} at {settings.width}x"
        f"{settings.height}, {truth.fps:g} fps",
        f"wrote {args.output} and its ground truth {args.output}.truth.npz",
    ]
