"""The ``tbha`` command line: everything the GUI does to a clip, scriptable.

    tbha run VIDEO -o OUT.bvh [options]     video to BVH (--smooth, --lock-feet: clean motion)
    tbha export POINTS.csv -o OUT.bvh [opts] 3D joints (from --points3d) to BVH
    tbha demo [--out DIR]                    render the built-in demo clip and run on it
    tbha render MOTION.bvh OUT.mp4 [opts]    the synthetic suit-video renderer
    tbha --version

Every failure prints one line on stderr and exits non-zero; nothing already on disk is
damaged (outputs are written to a temporary file and renamed). The details of a failure
(version, platform, traceback) go to ``tbha-cli.log`` in the platform's log folder
(``tbha_core.errors.log_folder``), never to the terminal.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn, TextIO, TypeVar

import numpy as np

from tbha_core._version import __version__
from tbha_core.errors import Cancelled, LogFile, TbhaError, log_folder

if TYPE_CHECKING:
    from tbha_core.smoothing import SmoothOptions

log = logging.getLogger("tbha")
#: Errors with their tracebacks, for the log file only (see :func:`_logging`).
report = logging.getLogger("tbha.cli")
report.propagate = False
LOG_NAME = "tbha-cli.log"


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line that says where to look."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message} (see '{self.prog} --help')\n")
        raise SystemExit(2)


class ProgressBar:
    """A text progress bar on stderr (redrawn in place on a terminal, sparse otherwise)."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.last_stage = ""
        self.last_pct = -1
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, stage: str) -> None:
        pct = int(100 * done / total) if total else 100
        if stage != self.last_stage:
            if self.last_stage and self.tty:
                self.stream.write("\n")
            self.last_stage, self.last_pct, self.t0 = stage, -1, time.perf_counter()
        if pct == self.last_pct:
            return
        if self.tty:
            bar = "#" * (pct // 4) + "." * (25 - pct // 4)
            rate = done / max(time.perf_counter() - self.t0, 1e-6)
            self.stream.write(f"\r{stage:<15} [{bar}] {pct:3d}% {done}/{total} ({rate:.0f}/s)")
            if done >= total:
                self.stream.write("\n")
        elif pct // 10 != self.last_pct // 10 or done >= total:
            self.stream.write(f"{stage}: {pct}% ({done}/{total})\n")
        self.last_pct = pct
        self.stream.flush()


def _add_calibration_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("camera (focal-length prior; see the README)")
    g.add_argument("--focal-mm", type=float, help="lens focal length in mm (with --sensor-mm)")
    g.add_argument("--sensor-mm", type=float, help="sensor width in mm along the image's long side")
    g.add_argument("--hfov", type=float, metavar="DEG", help="horizontal field of view in degrees")
    g.add_argument(
        "--calibration",
        choices=("auto", "tsai", "prior"),
        help="auto: pose from the prior, Tsai reported (default); tsai: the paper's method",
    )
    g.add_argument(
        "--pitch",
        type=_pitch_arg,
        metavar="DEG",
        help="how far the camera looks down, degrees (default: measured from the room's "
        "vertical lines, else 5)",
    )


def _pitch_arg(text: str) -> float:
    """``--pitch`` value: degrees down from level (negative: looking up)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected degrees, e.g. 10, got {text!r}") from None
    if not -60.0 <= v <= 80.0:
        raise argparse.ArgumentTypeError(
            f"expected -60 to 80 degrees down from level (negative: looking up), got {v:g}"
        )
    return v


def _gap_arg(text: str) -> int:
    """``--fill-gaps`` value: a whole number of frames, 0 or more."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of frames, got {text!r}") from None
    if not 0 <= n <= 10_000:
        raise argparse.ArgumentTypeError(f"expected 0 to 10000 frames, got {n}")
    return n


def _tolerance_arg(text: str) -> float:
    """``--tolerance`` value: a positive factor on every colour model's spread."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a factor such as 1.2, got {text!r}") from None
    if not (math.isfinite(x) and 0.25 <= x <= 4.0):  # the GUI slider's range
        raise argparse.ArgumentTypeError(f"expected a factor from 0.25 to 4, got {text!r}")
    return x


def _smooth_arg(text: str) -> SmoothOptions | None:
    """``--smooth`` value: auto, off, or a cutoff in Hz."""
    from tbha_core.smoothing import SmoothOptions

    word = text.strip().lower()
    if word == "off":
        return None
    if word == "auto":
        return SmoothOptions()
    try:
        hz = float(word)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected auto, off or a cutoff in Hz, got {text!r}"
        ) from None
    if not (math.isfinite(hz) and hz > 0):
        raise argparse.ArgumentTypeError(
            f"the cutoff must be a positive number of Hz, got {text!r}"
        )
    return SmoothOptions(cutoff_hz=hz)


def _add_clean_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("clean motion (see the README's 'Clean motion')")
    g.add_argument(
        "--smooth",
        type=_smooth_arg,
        default=None,
        metavar="auto|off|HZ",
        help="zero-lag Butterworth smoothing of the 3D joints: auto (a cutoff per joint from "
        "the residuals, punches kept), off (default) or one cutoff in Hz for all joints",
    )
    g.add_argument(
        "--lock-feet",
        action="store_true",
        help="find the feet's floor contacts and hold the feet there (knees follow by IK)",
    )


def _add_output_args(p: argparse.ArgumentParser) -> None:
    from tbha_core.presets import list_presets

    g = p.add_argument_group("BVH export (see the README's 'BVH export')")
    g.add_argument(
        "--preset",
        choices=[q.name for q in list_presets()],
        default="generic",
        help="skeleton naming and conventions: "
        + "; ".join(f"{q.name}: {q.title}" for q in list_presets())
        + " (default generic)",
    )
    g.add_argument("--units", choices=("cm", "m", "in"), default="cm", help="BVH units (cm)")
    g.add_argument(
        "--rotation-order",
        help="one rotation order for every joint, e.g. ZXY (default: the preset's own)",
    )
    g.add_argument("--tpose", action="store_true", help="insert a T-pose as frame 0")
    g.add_argument("--floor", action="store_true", help="feet on Y = 0 in the clip's lowest frame")
    g.add_argument(
        "--onto",
        type=Path,
        metavar="CHARACTER.bvh",
        help="write the motion on this character's skeleton (its names and OFFSETs)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tbha", description="Marker-suit video to 3D animation (BVH).")
    parser.add_argument("--version", action="version", version=f"tbha {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log details to stderr")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)

    run = sub.add_parser("run", help="track a suit video and write BVH")
    run.add_argument(
        "video", type=Path, nargs="?", help="the video (with --session: where it is now)"
    )
    run.add_argument("-o", "--output", type=Path, required=True, help="BVH file to write")
    run.add_argument(
        "--session",
        type=Path,
        help="a session saved by tbha-gui (.tbha): its video, suit, frame range, start-frame "
        "labels, corrections and settings; options given here override its settings",
    )
    run.add_argument("--suit", type=Path, help="suit profile JSON (default: the default suit)")
    run.add_argument("--height", type=float, help="actor's height in metres (1.75)")
    run.add_argument("--tracks", type=Path, help="also write the 2D tracks as CSV")
    run.add_argument("--points3d", type=Path, help="also write the 3D joints as CSV")
    run.add_argument(
        "--confidence",
        action="store_true",
        help="with --points3d: add a column 'confidence' (0-1) for each joint and frame",
    )
    run.add_argument("--start", type=int, help="first frame (0-based; 0)")
    run.add_argument("--end", type=int, help="stop before this frame")
    run.add_argument(
        "--fill-gaps",
        type=_gap_arg,
        metavar="N",
        help="fill a block's gaps of up to N missing frames by interpolation (0: off, the "
        "default); longer gaps stay missing",
    )
    run.add_argument(
        "--tolerance",
        type=_tolerance_arg,
        help="widen (>1) or narrow (<1) every colour's model, as the GUI's tolerance (1.0)",
    )
    run.add_argument(
        "--method",
        choices=("robust", "paper"),
        default="robust",
        help="robust (default) or the paper's plain method, for comparison",
    )
    _add_calibration_args(run)
    _add_clean_args(run)
    _add_output_args(run)

    export = sub.add_parser("export", help="write BVH from 3D joints (a --points3d CSV)")
    export.add_argument("points", type=Path, help="POINTS.csv: frame,joint,x,y,z in metres")
    export.add_argument("-o", "--output", type=Path, required=True, help="BVH file to write")
    export.add_argument("--fps", type=float, default=30.0, help="frames per second (30)")
    _add_clean_args(export)
    _add_output_args(export)

    demo = sub.add_parser("demo", help="render the built-in demo clip and run the pipeline on it")
    demo.add_argument("--out", type=Path, default=Path("tbha-demo"), help="folder for the results")

    render = sub.add_parser("render", help="render a suit video from a BVH motion (synthetic)")
    render.add_argument("motion", type=Path, help="BVH file (CMU or Poser naming)")
    render.add_argument("output", type=Path, help="video file to write (.mp4 or .avi)")
    from tbha_core.render_cli import add_render_args

    add_render_args(render)
    return parser


class _OneLine(logging.Formatter):
    """``tbha: warning: <the message's first line>``: never a traceback on the terminal."""

    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage().strip().splitlines()
        return f"tbha: {record.levelname.lower()}: {text[0] if text else ''}"


@contextlib.contextmanager
def _logging(verbose: bool) -> Iterator[LogFile]:
    """Warnings (INFO with -v) to stderr as one line each, and to the log file, for one run.

    The log file (``tbha-cli.log`` in :func:`tbha_core.errors.log_folder`) also gets every
    error with its traceback, through the ``tbha.cli`` logger (which the terminal never sees).
    """
    level = logging.INFO if verbose else logging.WARNING
    root = logging.getLogger()
    terminal = logging.StreamHandler(sys.stderr)
    terminal.setFormatter(_OneLine())
    terminal.setLevel(level)
    logfile = LogFile(log_folder() / LOG_NAME)
    logfile.setLevel(level)
    old_level = root.level
    root.setLevel(min(level, old_level) if old_level else level)
    root.addHandler(terminal)
    root.addHandler(logfile)
    report.addHandler(logfile)
    try:
        yield logfile
    finally:
        for logger in (root, report):
            logger.removeHandler(logfile)
        root.removeHandler(terminal)
        root.setLevel(old_level)
        logfile.close()


def _cmd_run(args: argparse.Namespace) -> int:
    from tbha_core.contact import ContactOptions
    from tbha_core.errors import InputError
    from tbha_core.pipeline import RunSettings, run
    from tbha_core.reconstruction import ReconstructOptions
    from tbha_core.tracking import TrackerOptions

    if args.confidence and args.points3d is None:
        raise InputError("--confidence goes with --points3d: give the POINTS.csv to write")
    given = _SessionRun.load(args) if args.session is not None else _SessionRun.none(args)
    s = given.settings
    tracker = s.tracker if s else TrackerOptions()
    start = _pick(args.start, given.start)

    settings = RunSettings(
        suit_path=args.suit,
        height=_pick(args.height, s.height if s else 1.75),
        focal_mm=_pick(args.focal_mm, s.focal_mm if s else None),
        sensor_mm=_pick(args.sensor_mm, s.sensor_mm if s else None),
        hfov_deg=_pick(args.hfov, s.hfov_deg if s else None),
        calibration=_pick(args.calibration, s.calibration if s else "auto"),
        start=start,
        end=_pick(args.end, given.end),
        tracker=TrackerOptions(
            method=args.method,
            fill_gaps=_pick(args.fill_gaps, tracker.fill_gaps),
            tolerance=_pick(args.tolerance, tracker.tolerance),
            window=tracker.window,
            max_lost_window=tracker.max_lost_window,
            low_confidence=tracker.low_confidence,
        ),
        reconstruction=ReconstructOptions(method=args.method, pitch_deg=args.pitch),
        units=args.units,
        rotation_order=args.rotation_order.upper() if args.rotation_order else None,
        preset=args.preset,
        tpose_frame=args.tpose,
        floor=args.floor,
        onto=args.onto,
        smoothing=args.smooth,
        feet=ContactOptions() if args.lock_feet else None,
        points_confidence=args.confidence,
    )
    result = run(
        given.video,
        settings,
        bvh_path=args.output,
        tracks_path=args.tracks,
        points_path=args.points3d,
        progress=ProgressBar(),
        suit=given.suit if args.suit is None else None,
        labels=given.labels if start == given.start else None,
        corrections=given.corrections,
    )
    for line in result.summary():
        print(line)
    print(f"wrote {args.output}")
    return 0


_T = TypeVar("_T")


def _pick(value: _T | None, saved: _T) -> _T:
    """An option given on the command line, else the session's (or the default)."""
    return saved if value is None else value


@dataclass(frozen=True)
class _SessionRun:
    """What ``tbha run --session`` takes from the session file (or nothing, without one)."""

    video: Path
    settings: Any  # SessionSettings | None
    suit: Any  # Suit | None
    start: int
    end: int | None
    labels: Any  # (16, 2) array | None
    corrections: dict[int, dict[int, tuple[float, float]]]

    @classmethod
    def none(cls, args: argparse.Namespace) -> _SessionRun:
        from tbha_core.errors import InputError

        if args.video is None:
            raise InputError("give the video to track (tbha run VIDEO -o OUT.bvh) or --session")
        return cls(args.video, None, None, 0, None, None, {})

    @classmethod
    def load(cls, args: argparse.Namespace) -> _SessionRun:
        from tbha_core.errors import InputError
        from tbha_core.session import MissingVideoError, Session

        try:
            session, video = Session.load(args.session, video_path=args.video)
        except MissingVideoError as exc:
            raise InputError(
                f"the session's video {exc.video_path} is missing; give where it is now: "
                f"tbha run VIDEO --session {args.session} -o {args.output}"
            ) from None
        if video is None or session.video is None:
            raise InputError(f"{args.session} has no video yet; open one in tbha-gui first")
        path = Path(video.path)
        video.close()
        labels = session.labels
        return cls(
            path,
            session.settings,
            session.suit,
            session.start,
            session.end,
            None if labels is None or not np.isfinite(labels).all(axis=1).any() else labels,
            {f: dict(row) for f, row in session.saved_corrections().items()},
        )


def _cmd_export(args: argparse.Namespace) -> int:
    from tbha_core.bvh_write import save_bvh, write_bvh
    from tbha_core.contact import lock_feet
    from tbha_core.points import read_points
    from tbha_core.retarget import retarget
    from tbha_core.smoothing import smooth

    points = read_points(args.points, fps=args.fps)
    if args.smooth is not None:
        points = smooth(points, args.fps, args.smooth)
    if args.lock_feet:
        points, _ = lock_feet(points, args.fps)
    xyz = points.xyz
    if args.onto is not None:
        bvh = retarget(xyz, args.fps, args.onto)
        save_bvh(args.output, bvh)
    else:
        order = args.rotation_order.upper() if args.rotation_order else None
        bvh = write_bvh(
            args.output,
            xyz,
            None,
            args.fps,
            units=args.units,
            rotation_order=order,
            preset=args.preset,
            tpose_frame=args.tpose,
            floor=args.floor,
        )
    print(f"wrote {args.output}: {bvh.n_joints} joints, {bvh.n_frames} frames")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from tbha_core.demo import run_demo

    for line in run_demo(args.out, progress=ProgressBar()):
        print(line)
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from tbha_core.render_cli import run_render

    for line in run_render(args, progress=ProgressBar()):
        print(line)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    commands = {"run": _cmd_run, "export": _cmd_export, "demo": _cmd_demo, "render": _cmd_render}
    with _logging(args.verbose) as logfile:
        try:
            return commands[args.command](args)
        except Cancelled:
            sys.stderr.write("tbha: cancelled\n")
            return 130
        except KeyboardInterrupt:
            sys.stderr.write("\ntbha: interrupted; no output was changed\n")
            return 130
        except TbhaError as exc:
            report.warning("%s: %s", type(exc).__name__, exc, exc_info=True)
            sys.stderr.write(f"tbha: error: {_first_line(exc)}\n")
            return exc.exit_code
        except MemoryError:
            report.error("out of memory", exc_info=True)
            sys.stderr.write(
                "tbha: error: out of memory; try a shorter frame range (--start/--end)\n"
            )
            return 3
        except Exception as exc:  # a bug: one line for the user, the traceback in the log
            report.error("internal error", exc_info=True)
            where = f" (details in {logfile.baseFilename})" if _written(logfile) else ""
            sys.stderr.write(
                f"tbha: internal error: {type(exc).__name__}: {_first_line(exc)}{where}; "
                "please report it\n"
            )
            return 70


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def _written(logfile: LogFile) -> bool:
    logfile.flush()
    return Path(logfile.baseFilename).is_file()


if __name__ == "__main__":
    raise SystemExit(main())
