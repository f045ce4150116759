"""Probe cases for issue 5's suite: combinations neither earlier set has, to find failures.

Made after the suite and the held-out cases, each combining two or three of the issue's
variations (camera yaw with pitch and clutter, a rolled camera, dim light with motion blur on
boxing, a near camera, squats and punches side-on). Their first run found three gross
failures, all since fixed: start frames labelled wrong (a rolled march's left arm and leg
traded blocks; a cluttered march at 45° yaw and 15° pitch read upside down) and a boxer's
shoulder taking the hip joint's block for 44 frames. ``suite3d.py --set probe`` measures them.
"""

from __future__ import annotations

from _clips import Clip, bvh_data
from suite import ALT_SUIT, BASE, cam, facing_camera, proc, walk

from tbha_core.motion_io import load_motion
from tbha_core.render import LightSettings
from tbha_core.render.scene import BodySettings, EffectsSettings
from tbha_core.suit import Suit


def _capture(name: str, start_s: float):  # type: ignore[no-untyped-def]
    def make():  # type: ignore[no-untyped-def]
        return facing_camera(load_motion(bvh_data(name), start_s=start_s, duration_s=5.0, fps=30.0))

    return make


def _case(name: str, motion, settings, source: str, suit: Suit | None = None):  # type: ignore[no-untyped-def]
    return Clip(name, motion, settings, source), suit


PROBE: dict[str, tuple[Clip, Suit | None]] = {
    "p-march-y45p15-clut": _case(
        "p-march-y45p15-clut",
        proc("march", seed=41),
        BASE.replace(camera=cam(yaw_deg=45, pitch_deg=15, height=2.0), background="cluttered"),
        "p1",
    ),
    "p-walk-1080-noise": _case(
        "p-walk-1080-noise",
        walk,
        BASE.replace(
            width=1920, height=1080, effects=EffectsSettings(noise_sigma=5.0, jpeg_quality=40)
        ),
        "p2",
    ),
    "p-box-dim-blur": _case(
        "p-box-dim-blur",
        _capture("Boxing_Toes.bvh", 4.0),
        BASE.replace(
            light=LightSettings(exposure=0.6, flicker_amp=0.1, flicker_hz=2.5),
            effects=EffectsSettings(shutter=0.5),
        ),
        "p3",
    ),
    "p-wave-alt-y30": _case(
        "p-wave-alt-y30",
        proc("wave", seed=42),
        BASE.replace(camera=cam(yaw_deg=-30)),
        "p4",
        ALT_SUIT,
    ),
    "p-hops-short": _case(
        "p-hops-short",
        _capture("01_01.bvh", 3.0),
        BASE.replace(camera=cam(distance=5.0), body=BodySettings(build=0.9)),
        "p5",
    ),
    "p-kick-tall-p20": _case(
        "p-kick-tall-p20",
        proc("kick", height=1.95, seed=43, limb_scale={"leg": 1.05}),
        BASE.replace(camera=cam(pitch_deg=20, height=2.4, distance=4.6)),
        "p6",
    ),
    "p-turn-vga-clut": _case(
        "p-turn-vga-clut",
        proc("turn", seed=44),
        BASE.replace(width=640, height=480, background="cluttered"),
        "p7",
    ),
    "p-jacks-near": _case(
        "p-jacks-near", proc("jacks", seed=45), BASE.replace(camera=cam(distance=3.4)), "p8"
    ),
    "p-squat-y45": _case(
        "p-squat-y45", proc("squat", seed=46), BASE.replace(camera=cam(yaw_deg=45)), "p9"
    ),
    "p-punch-tungsten-y60": _case(
        "p-punch-tungsten-y60",
        proc("punch", seed=47),
        BASE.replace(camera=cam(yaw_deg=60), light=LightSettings(colour_cast=(1.0, 0.8, 0.55))),
        "p10",
    ),
    "p-march-short155": _case(
        "p-march-short155",
        proc("march", height=1.55, seed=48, limb_scale={"arm": 0.95}),
        BASE.replace(camera=cam(yaw_deg=15)),
        "p11",
    ),
    "p-march-roll": _case(
        "p-march-roll", proc("march", seed=49), BASE.replace(camera=cam(roll_deg=4.0)), "p12"
    ),
}
