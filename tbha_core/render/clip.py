"""Rendering a Motion into a suit video and its ground truth.

:class:`Renderer` holds what is fixed over a clip (camera, room, palette, noise); its
:meth:`Renderer.frame` draws any frame on its own (random access, same pixels as in the
clip). :func:`render_clip` writes every frame to a video and the truth beside it, under a
temporary name renamed over the target only once the video reads back whole.
Frames are BGR uint8, like :mod:`tbha_core.video`.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import queue
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from tbha_core.atomic import all_or_nothing, check_writable
from tbha_core.camera import Camera
from tbha_core.errors import OutputError
from tbha_core.motion import Motion
from tbha_core.progress import CancelToken, Progress, check, report
from tbha_core.render import body as bodymod
from tbha_core.render.background import render_background
from tbha_core.render.effects import (
    NoiseBank,
    average_frames,
    brightness_gain,
    camera_pass,
    draw_shadow,
)
from tbha_core.render.raster import (
    draw_body,
    head_block_point,
    make_palette,
    nominal_shade,
    ray_grid,
    shading_for,
    visibility,
)
from tbha_core.render.scene import RenderSettings
from tbha_core.render.truth import GroundTruth, save_truth, truth_path_for
from tbha_core.skeleton import INDEX, JOINTS, N_JOINTS
from tbha_core.suit import SuitLike

log = logging.getLogger(__name__)
_HEAD = INDEX["head"]


@dataclass(frozen=True, slots=True)
class RenderedFrame:
    """One frame and its truth (see :class:`~tbha_core.render.truth.GroundTruth` for units).

    image: (H, W, 3) uint8 BGR. joints2d, blocks2d: (16, 2) px. blocks3d: (16, 3) m.
    visible, area_px: (16,).
    """

    image: np.ndarray
    joints3d: np.ndarray
    joints2d: np.ndarray
    blocks3d: np.ndarray
    blocks2d: np.ndarray
    visible: np.ndarray
    area_px: np.ndarray


def _default_suit() -> SuitLike:
    from tbha_core.suit import default_suit

    return default_suit()


class Renderer:
    """Draws frames of ``motion`` as ``settings`` say, in ``suit`` (default: the default suit)."""

    def __init__(
        self, motion: Motion, settings: RenderSettings, suit: SuitLike | None = None
    ) -> None:
        self.settings = settings
        self.suit = suit if suit is not None else _default_suit()
        fps = settings.fps if settings.fps is not None else motion.fps
        self.motion = motion.resampled(fps)
        self.fps = float(fps)
        pos = self.motion.positions
        hip = pos[:, INDEX["hip"]]
        self.actor_centre = np.array([hip[:, 0].mean(), 0.0, hip[:, 2].mean()])
        self.camera: Camera = settings.camera.build(
            settings.width, settings.height, self.actor_centre
        )
        b = settings.body
        height = b.height if b.height is not None else bodymod.estimate_height(pos)
        self.shape = bodymod.BodyShape(height, b.build, b.block_size)
        lt = settings.light
        self.shading = shading_for(
            self.camera, lt.ambient, lt.key, lt.key_from, lt.specular, lt.colour_cast, lt.exposure
        )
        blocks_rgb = [
            tuple(float(c) for c in self.suit.colours.get(self.suit.joints[j], (0, 0, 0)))
            for j in JOINTS
        ]
        # The head's block is the hair (black); a suit that gives the head a colour wears a cap.
        head_colour = self.suit.joints.get("head", "black")
        hair = b.hair_rgb
        if head_colour != "black" and head_colour in self.suit.colours:
            hair = tuple(float(c) for c in self.suit.colours[head_colour])  # type: ignore[assignment]
        self.palette = make_palette(
            b.suit_rgb,
            b.skin_rgb,
            hair,
            blocks_rgb,  # type: ignore[arg-type]
            nominal_shade(lt.ambient, lt.key),
        )
        self.grid = ray_grid(self.camera)
        self.background, self.floor = render_background(
            self.camera, self.actor_centre, settings.background, lt, settings.seed
        )
        fx = settings.effects
        self.noise = NoiseBank(settings.height, settings.width, fx.noise_sigma, settings.seed)
        log.debug(
            "renderer ready: %d frames, f=%.1f px, actor %.2f m",
            self.n_frames,
            self.camera.f,
            height,
        )

    @property
    def n_frames(self) -> int:
        return self.motion.n_frames

    def pose_at(self, time_s: float) -> np.ndarray:
        """Joint positions (16, 3) at ``time_s``, linearly interpolated between frames."""
        x = float(np.clip(time_s * self.fps, 0.0, self.n_frames - 1))
        i = int(np.floor(x))
        w = x - i
        p = self.motion.positions
        if w < 1e-9 or i + 1 >= self.n_frames:
            return p[i].copy()
        return (1.0 - w) * p[i] + w * p[i + 1]

    def _body(self, image: np.ndarray, pose: np.ndarray, measure: bool, shadow: bool = True):  # type: ignore[no-untyped-def]
        prims = bodymod.primitives(pose, self.shape)
        blocks = bodymod.blocks(pose, self.shape, prims)
        frames = bodymod.body_frames(pose)
        if shadow:
            draw_shadow(image, self.floor, self.camera, prims, self.settings.light)
        buf = draw_body(
            image,
            self.camera,
            prims,
            blocks,
            frames,
            self.palette,
            self.shading,
            self.grid,
            measure=measure,
        )
        return prims, blocks, buf

    def frame(self, index: int) -> RenderedFrame:
        """Frame ``index`` (0-based) and its truth; deterministic given the settings."""
        if not 0 <= index < self.n_frames:
            raise IndexError(f"frame {index} is outside 0..{self.n_frames - 1}")
        fx = self.settings.effects
        rng = np.random.default_rng([self.settings.seed, 0x5EED, index])
        pose = self.motion.positions[index]
        image = self.background.copy()
        if fx.shutter > 0 and fx.blur_samples > 1:
            # Motion blur: the mean of sub-frames spread over the open shutter, centred on the
            # frame's instant (the middle sub-frame, which the truth describes). The soft
            # shadow is drawn once, at the frame's instant.
            prims = bodymod.primitives(pose, self.shape)
            draw_shadow(image, self.floor, self.camera, prims, self.settings.light)
            n = fx.blur_samples
            subs, boxes = [], []
            for k in range(n):
                sub = image.copy()
                if k == n // 2:
                    prims, blocks, buf = self._body(sub, pose, True, shadow=False)
                    b = buf.box
                else:
                    dt = fx.shutter * (k / (n - 1) - 0.5) / self.fps
                    b = self._body(sub, self.pose_at(index / self.fps + dt), False, False)[2].box
                subs.append(sub)
                if b is not None:
                    boxes.append(b)
            if boxes:
                x0, y0 = min(b[0] for b in boxes), min(b[1] for b in boxes)
                x1, y1 = max(b[2] for b in boxes), max(b[3] for b in boxes)
                image[y0:y1, x0:x1] = average_frames([f[y0:y1, x0:x1] for f in subs])
        else:
            prims, blocks, buf = self._body(image, pose, True)
        gain = brightness_gain(index, self.fps, self.settings.light, fx, rng)
        image = camera_pass(image, gain, fx, self.noise.sample(rng))

        blocks3d = np.array([b.centre for b in blocks])
        if buf.hair_centroid is not None:
            head = next(p for p in prims if p.name == "head")
            q = head_block_point(self.camera, head, buf.hair_centroid)
            if q is not None:
                blocks3d[_HEAD] = q
        return RenderedFrame(
            image=image,
            joints3d=pose.copy(),
            joints2d=self.camera.project(pose),
            blocks3d=blocks3d,
            blocks2d=self.camera.project(blocks3d),
            visible=visibility(buf),
            area_px=buf.pixels.copy(),
        )

    def suit_json(self) -> str:
        return json.dumps(
            {
                "colours": {k: list(v) for k, v in self.suit.colours.items()},
                "joints": dict(self.suit.joints),
            },
            sort_keys=True,
        )


def render_frame(
    motion: Motion, index: int, settings: RenderSettings, *, suit: SuitLike | None = None
) -> RenderedFrame:
    """One frame of ``motion`` as :func:`render_clip` would draw it (builds the scene each call:
    use :class:`Renderer` for many frames)."""
    return Renderer(motion, settings, suit).frame(index)


class _Writer:
    """cv2.VideoWriter on its own thread, so encoding overlaps rendering; writes ``path``,
    names ``target`` (the file it will become) in its errors."""

    def __init__(
        self, path: Path, target: Path, codec: str, fps: float, size: tuple[int, int]
    ) -> None:
        self.writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*codec), fps, size)
        if not self.writer.isOpened():
            raise OutputError(
                f"cannot write video {target} with codec {codec!r}: check that the folder exists "
                f"and is writable, and use mp4v with .mp4, MJPG with .avi or VP90 with .webm"
            )
        self.q: queue.Queue[np.ndarray | None] = queue.Queue(maxsize=4)
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name="tbha-video-writer", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while True:
            f = self.q.get()
            if f is None:
                break
            try:
                self.writer.write(f)
            except Exception as exc:  # cv2 errors surface in the rendering thread
                self.error = exc

    def put(self, frame: np.ndarray) -> None:
        if self.error is not None:
            raise OutputError(f"video writer failed: {self.error}")
        self.q.put(frame)

    def close(self) -> None:
        self.q.put(None)
        self.thread.join()
        self.writer.release()
        if self.error is not None:
            raise OutputError(f"video writer failed: {self.error}")


def _temporary_beside(out: Path) -> Path:
    """An empty file beside ``out`` whose name ends in ``out``'s extension (OpenCV's writer
    picks the container from it), with the permissions a plain ``open`` would give."""
    try:
        fd, tmp = tempfile.mkstemp(
            prefix=f".{out.stem}.", suffix=f".partial{out.suffix}", dir=out.parent
        )
    except OSError as exc:
        raise OutputError(f"cannot write video {out}: {exc.strerror or exc}") from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    return Path(tmp)


def _check_reads_back(tmp: Path, n_frames: int, out: Path) -> None:
    """Raise :class:`OutputError` unless ``tmp`` opens as a video of ``n_frames`` frames.

    cv2.VideoWriter reports no failed write: a full disk leaves a file without its index
    (an MP4's moov atom, an AVI's idx1), which does not open.
    """
    cap = cv2.VideoCapture(str(tmp))
    try:
        got = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else -1
    finally:
        cap.release()
    if got != n_frames:
        raise OutputError(
            f"cannot write video {out}: the written file does not read back "
            f"({'unreadable' if got < 0 else f'{got} of {n_frames} frames'}); "
            f"check that the disk has free space and try again"
        )
    try:  # on the disk before it replaces anything
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        raise OutputError(f"cannot write video {out}: {exc.strerror or exc}") from None


def render_clip(
    motion: Motion,
    out_path: str | os.PathLike[str],
    settings: RenderSettings,
    *,
    suit: SuitLike | None = None,
    progress: Progress | None = None,
    cancel: CancelToken | None = None,
) -> GroundTruth:
    """Render ``motion`` to the video ``out_path`` and its truth to ``<out_path>.truth.npz``.

    Returns the :class:`GroundTruth`. The video is written under a temporary name beside
    ``out_path`` and renamed over it (and the truth over its own) only when it reads back
    with every frame: on cancel or error (a full disk) an earlier video and truth stay whole
    and no temporary file is left.
    """
    out = Path(out_path)
    check_writable(out)
    renderer = Renderer(motion, settings, suit)
    F = renderer.n_frames
    arrays = {
        k: np.zeros((F, N_JOINTS, d))
        for k, d in (("joints3d", 3), ("joints2d", 2), ("blocks3d", 3), ("blocks2d", 2))
    }
    visible = np.zeros((F, N_JOINTS))
    area = np.zeros((F, N_JOINTS))
    tmp = _temporary_beside(out)
    try:
        writer = _Writer(
            tmp, out, settings.effects.codec, renderer.fps, (settings.width, settings.height)
        )
        ok = False
        try:
            for i in range(F):
                check(cancel)
                fr = renderer.frame(i)
                writer.put(fr.image)
                for k in arrays:
                    arrays[k][i] = getattr(fr, k)
                visible[i], area[i] = fr.visible, fr.area_px
                report(progress, i + 1, F, "rendering")
            writer.close()
            ok = True
        finally:
            if not ok:
                with contextlib.suppress(OutputError):
                    writer.close()
        _check_reads_back(tmp, F, out)
        truth = GroundTruth(
            camera=renderer.camera,
            fps=renderer.fps,
            visible=visible,
            area_px=area,
            settings=settings.to_json(),
            suit=renderer.suit_json(),
            **arrays,
        )
        with all_or_nothing():  # the truth is renamed after the video, or not at all
            save_truth(truth, truth_path_for(out))
            try:
                os.replace(tmp, out)
            except OSError as exc:
                raise OutputError(f"cannot write video {out}: {exc.strerror or exc}") from None
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()  # gone already when renamed
    log.info("rendered %d frames to %s", F, out)
    return truth
