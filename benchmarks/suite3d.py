"""Issue 5's suite, 3D only, from cached tracks: where each case's 3D error comes from.

    python benchmarks/suite3d.py [--set suite|holdout|probe|all] [--cases a,b,...]
                                 [--methods robust,paper] [--split]

The clips and cases are those of ``benchmarks/suite.py``, or with ``--set holdout`` the
held-out ones of ``benchmarks/holdout.py``, or with ``--set probe`` the probe cases of
``benchmarks/probe.py`` (``--set all``: suite and held-out, each set's mean printed).
Each case is tracked once per method (robust and paper tracking) and the tracks are kept in
``$TBHA_TRACK_CACHE`` (default ``tracks/`` in the clips' cache; keyed by the tracker's source
too), so the 3D can be re-run quickly. For each case and method it prints the 3D MPJPE
after one similarity alignment over the clip, as the suite computes it (tracked 2D, calibrated
camera). With ``--split`` it also prints, for the robust method, the MPJPE from the truth's 2D
blocks (the rendered blocks' projections, hidden where less than half of a block is seen)
with the renderer's true camera, and with the camera calibrated from those blocks: the error
of the reconstruction alone, then with the calibration's, then with the tracker's.
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _clips import Clip, cache_dir, rendered, room_up  # noqa: E402
from holdout import HOLDOUT  # noqa: E402
from probe import PROBE  # noqa: E402
from suite import CASES  # noqa: E402

from tbha_core.calibration import calibrate, focal_prior  # noqa: E402
from tbha_core.camera import Camera  # noqa: E402
from tbha_core.metrics import known_share, mpjpe_mm  # noqa: E402
from tbha_core.reconstruction import ReconstructOptions, reconstruct  # noqa: E402
from tbha_core.render.body import estimate_height  # noqa: E402
from tbha_core.suit import default_suit  # noqa: E402
from tbha_core.tracking import TrackerOptions, first_frame, track  # noqa: E402
from tbha_core.tracks import JointState, Tracks2D  # noqa: E402
from tbha_core.video import open_video  # noqa: E402

ALL_CASES = {**CASES, **HOLDOUT, **PROBE}


def track_cache() -> Path:
    d = Path(os.environ.get("TBHA_TRACK_CACHE", cache_dir() / "tracks"))
    d.mkdir(parents=True, exist_ok=True)
    return d


#: The tracker's modules: a change to any of them tracks the clips again.
_TRACKER = (
    "tracking",
    "tracker",
    "tether",
    "room",
    "labelling",
    "anatomy",
    "blocks",
    "colour",
    "swaps",
    "video",
)


def _tracker_key() -> str:
    core = Path(__file__).resolve().parents[1] / "tbha_core"
    h = hashlib.sha1()
    for name in _TRACKER:
        h.update((core / f"{name}.py").read_bytes())
    return h.hexdigest()[:10]


def cached_tracks(name: str, path: Path, method: str) -> Tracks2D:
    """The case's tracks by ``method``'s tracker, tracked once and cached (keyed by the clip
    and the tracker's source)."""
    npz = track_cache() / f"{path.stem}-{method}-{_tracker_key()}.tracks.npz"
    if not npz.exists():
        suit = ALL_CASES[name][1] or default_suit()
        with open_video(path) as video:
            labels = first_frame(video, suit)
            t = track(video, suit, labels=labels, options=TrackerOptions(method=method))
        np.savez(
            npz,
            frames=t.frames,
            xy=t.xy,
            confidence=t.confidence,
            state=t.state,
            area=t.area if t.area is not None else np.full(t.state.shape, np.nan),
            image_size=np.array(t.image_size),
            fps=np.array(t.fps),
        )
    with np.load(npz) as z:
        w, h = (int(v) for v in z["image_size"])
        return Tracks2D(
            z["frames"],
            z["xy"],
            z["confidence"],
            z["state"],
            image_size=(w, h),
            fps=float(z["fps"]),
            area=z["area"],
        )


def truth_tracks(truth, frames: np.ndarray, size: tuple[int, int], fps: float) -> Tracks2D:  # type: ignore[no-untyped-def]
    """Tracks from the truth's 2D blocks, missing where less than half a block is seen, with
    the blocks' rendered areas: the depth programme weighs a block's area in the image as the
    tracker measures it, and without them these tracks would lack a cue the tracked ones
    have (h-jacks-y45 from the tracked 2D: 24.7 mm with the areas, 95.6 without)."""
    xy = np.array(truth.blocks2d[frames], dtype=float)
    seen = truth.visible[frames] > 0.5
    xy[~seen] = np.nan
    area = np.where(seen, np.asarray(truth.area_px[frames], dtype=float), np.nan)
    state = np.where(seen, JointState.TRACKED, JointState.MISSING).astype(np.uint8)
    return Tracks2D(frames, xy, seen.astype(float), state, image_size=size, fps=fps, area=area)


def solve(
    tracks: Tracks2D, camera: Camera | None, height: float, method: str, path: Path | None = None
) -> np.ndarray:
    """The 3D joints as ``tbha run`` makes them, from ``camera`` (None: calibrated from the
    tracks) and the pitch measured on the clip at ``path`` (None: the prior's)."""
    if camera is None:
        camera = calibrate(tracks, height=height, prior=focal_prior(*tracks.image_size)).camera
    up = room_up(path, tracks, camera) if path is not None and method != "paper" else {}
    options = ReconstructOptions(method=method, **up)  # type: ignore[arg-type]
    return reconstruct(tracks, camera, height=height, options=options).xyz


def run_case(name: str, methods: list[str], split: bool) -> dict[str, float]:
    clip, suit = ALL_CASES[name]
    suit = suit or default_suit()
    clip = Clip(clip.name, clip.motion, clip.settings, clip.source + f" suit={suit.name}")
    path, truth = rendered(clip, suit=suit)
    height = estimate_height(truth.joints3d)
    out: dict[str, float] = {}
    cells = []
    for method in methods:
        tracks = cached_tracks(name, path, method)
        want = truth.joints3d[tracks.frames]
        if split and method == "robust":
            tt = truth_tracks(truth, tracks.frames, tracks.image_size, tracks.fps)
            for key, cam in (("truecam", truth.camera), ("calib", None)):
                try:
                    out[key] = mpjpe_mm(solve(tt, cam, height, method, path), want)
                except Exception as exc:  # a failure is a result here
                    out[key] = float("nan")
                    print(f"  {name} {key}: {exc}")
                cells.append(f"truth2d+{key} {out[key]:6.1f}")
        t0 = time.perf_counter()
        try:
            xyz = solve(tracks, None, height, method, path)
            out[method], known = mpjpe_mm(xyz, want), known_share(xyz)
        except Exception as exc:
            out[method] = known = float("nan")
            print(f"  {name} {method}: {exc}")
        took = time.perf_counter() - t0
        cells.append(f"{method} {out[method]:6.1f} ({100 * known:3.0f}% known, {took:4.1f} s)")
    print(f"{name:<20}" + "  ".join(cells), flush=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", choices=("suite", "holdout", "probe", "all"), default="suite")
    ap.add_argument("--cases", default=None, help="comma-separated names (default: the set's)")
    ap.add_argument("--methods", default="robust,paper")
    ap.add_argument("--split", action="store_true", help="also truth 2D, true and calibrated")
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)
    methods = args.methods.split(",")
    sets = {"suite": list(CASES), "holdout": list(HOLDOUT), "probe": list(PROBE)}
    if args.set == "all":
        sets["all"] = list(CASES) + list(HOLDOUT)
    names = args.cases.split(",") if args.cases else sets[args.set if args.set != "all" else "all"]
    rows = {c: run_case(c, methods, args.split) for c in names}
    keys = (["truecam", "calib"] if args.split and "robust" in methods else []) + methods
    for label, members in sets.items():
        got = [rows[c] for c in members if c in rows]
        if got and (args.set == "all" or label == args.set):
            print(
                f"mean MPJPE ({label}, {len(got)} cases): "
                + ", ".join(f"{k} {np.nanmean([r[k] for r in got]):.1f} mm" for k in keys)
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
