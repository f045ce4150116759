"""How ``v2_demo_12frames.tbha`` was made (run once with the TBHA that introduced session
version 2, whose 3D points keep each joint's confidence; the file is kept as that version
wrote it, so that later versions are tested on it).

    python tests/data/sessions/make_v2_session.py OUT_DIR

The same work as ``make_v1_session.py`` (12 frames of the demo clip at 640x360, labels on
frame 0, tracks, two corrections, the 3D skeleton, a few settings, frame 7), done and saved by
version 2: ``OUT_DIR/v2_demo_12frames.tbha`` beside ``OUT_DIR/clip.mp4``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from make_v1_session import main as make_session  # the same steps, run by this TBHA


def main(out: Path) -> Path:
    written = make_session(out)
    assert json.loads(written.read_text(encoding="utf-8"))["version"] == 2
    return written.replace(out / "v2_demo_12frames.tbha")


if __name__ == "__main__":
    print(main(Path(sys.argv[1])))
