"""``tbha run``'s tracker options: gaps filled up to N frames, the colour tolerance."""

from __future__ import annotations

from pathlib import Path

import pytest

import tbha_core.pipeline
from tbha_core.cli import main
from tbha_core.errors import TbhaError


def test_bad_values_are_one_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = str(tmp_path / "o.bvh")
    for flag, value, expect in (
        ("--fill-gaps", "two", "number of frames"),
        ("--fill-gaps", "-1", "0 to 10000"),
        ("--tolerance", "wide", "factor"),
        ("--tolerance", "9", "0.25 to 4"),
        ("--tolerance", "nan", "0.25 to 4"),
    ):
        with pytest.raises(SystemExit) as stop:
            main(["run", "x.mp4", "-o", out, flag, value])
        err = capsys.readouterr().err.strip().splitlines()
        assert stop.value.code == 2 and len(err) == 1, err
        assert flag in err[0] and expect in err[0], err


def test_the_values_reach_the_tracker(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    seen = {}

    def fake_run(video, settings, **kw):  # type: ignore[no-untyped-def]
        seen["tracker"] = settings.tracker
        raise TbhaError("stopped here by the test")

    monkeypatch.setattr(tbha_core.pipeline, "run", fake_run)
    args = ["run", str(tmp_path / "x.mp4"), "-o", str(tmp_path / "o.bvh")]
    code = TbhaError("").exit_code  # the run was reached and stopped, nothing else failed
    assert main(args + ["--fill-gaps", "4", "--tolerance", "1.5"]) == code
    assert seen["tracker"].fill_gaps == 4 and seen["tracker"].tolerance == 1.5
    assert main(args) == code
    assert seen["tracker"].fill_gaps == 0 and seen["tracker"].tolerance == 1.0
