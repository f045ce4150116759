"""Benchmark clips: rendered once from known motion and cached, so every run compares alike.

The cache lives in ``$TBHA_BENCH_CACHE`` or ``~/.cache/tbha/bench``; a clip is keyed by a
hash of its motion source and render settings, so changing either renders it anew.
"""

from __future__ import annotations

import hashlib
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tbha_core.motion import Motion  # noqa: E402


@dataclass(frozen=True)
class Clip:
    name: str
    motion: Callable[[], Motion]
    settings: object  # RenderSettings
    source: str  # what the motion is, for the cache key and the report


def room_up(path: Path, tracks, camera) -> dict[str, float | None]:  # type: ignore[no-untyped-def]
    """``ReconstructOptions`` pitch_deg and roll_deg as ``tbha run`` measures them on this
    clip's first tracked frame (:func:`tbha_core.vertical.clip_up`); pitch None where the
    prior stands."""
    from tbha_core.vertical import clip_up

    pitch, roll, _ = clip_up(path, tracks, camera)
    return {"pitch_deg": pitch, "roll_deg": roll}


def cache_dir() -> Path:
    d = Path(os.environ.get("TBHA_BENCH_CACHE", Path.home() / ".cache" / "tbha" / "bench"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def rendered(clip: Clip, progress=None, suit=None) -> tuple[Path, object]:  # type: ignore[no-untyped-def]
    """(video path, GroundTruth) of a clip, rendering it if it is not cached."""
    from tbha_core.render import load_truth, render_clip

    key = hashlib.sha1((clip.source + clip.settings.to_json()).encode()).hexdigest()[:12]
    video = cache_dir() / f"{clip.name}-{key}.mp4"
    truth = Path(str(video) + ".truth.npz")
    if not (video.exists() and truth.exists()):
        render_clip(clip.motion(), video, clip.settings, suit=suit, progress=progress)
    return video, load_truth(truth)


def vp9_copy(video: Path) -> Path:
    """The rendered clip re-encoded as VP9 (WebM), made once and cached beside it.

    The renderer writes MPEG-4 Part 2, the one fast encoder OpenCV's wheels carry; it decodes
    at about 830 Mpixel/s here (~900 fps at 720p), faster per pixel than the codecs home video
    arrives in: the real clips of tests/data/video decode at 580 Mpixel/s (H.264, 1080x1920 at
    279 fps) and 350 Mpixel/s (VP9, 1768x994 at 198 fps), and the issue quotes 720p H.264 at
    ~350 fps. OpenCV's wheels cannot write H.264, so VP9 stands for the slower real-world
    decoders: the same frames, ~400 fps at 720p.
    """
    import cv2

    out = video.with_suffix(".vp9.webm")
    if out.exists():
        return out
    cap = cv2.VideoCapture(str(video))
    size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    tmp = out.with_name(out.stem + ".part.webm")
    writer = cv2.VideoWriter(
        str(tmp), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*"VP90"), cap.get(cv2.CAP_PROP_FPS), size
    )
    if not writer.isOpened():
        raise RuntimeError("this OpenCV cannot write VP9")
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        writer.write(frame)
    writer.release()
    cap.release()
    tmp.replace(out)
    return out


def bvh_data(name: str) -> Path:
    return ROOT / "tests" / "data" / "bvh" / name
