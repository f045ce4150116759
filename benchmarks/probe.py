"""Probe cases for issue 5's suite: combinations neither earlier set has, to find failures.

Made after the suite and the held-out cases, in five rounds of twelve, each case combining two
or three of the issue's variations (camera yaw with pitch and clutter, a rolled camera, dim
light with motion blur on boxing, a near or far camera at 640x480, squats and punches
side-on, boxing in a cluttered room, a march from 60° to the side). Each round was run on
the tracker the earlier rounds had fixed; the failures they found and what was done about
them are in ``benchmarks/RESULTS.md``. The fifth puts each case in a cluttered room of its
own (the first four share one room). ``suite3d.py --set probe`` measures them.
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


def _more(name: str, motion, settings, suit: Suit | None = None):  # type: ignore[no-untyped-def]
    return name, _case(name, motion, settings, name, suit)


#: Rounds two to four, each made after the last round's fixes.
PROBE.update(
    [
        _more(
            "q-jacks-y60-dim",
            proc("jacks", seed=51),
            BASE.replace(
                camera=cam(yaw_deg=60),
                light=LightSettings(exposure=0.6, flicker_amp=0.08, flicker_hz=1.0),
            ),
        ),
        _more(
            "q-wave-p20-1080",
            proc("wave", seed=52),
            BASE.replace(width=1920, height=1080, camera=cam(pitch_deg=20, height=2.3)),
        ),
        _more("q-punch-clut", proc("punch", seed=53), BASE.replace(background="cluttered")),
        _more(
            "q-kick-alt-y-30",
            proc("kick", seed=54),
            BASE.replace(camera=cam(yaw_deg=-30)),
            ALT_SUIT,
        ),
        _more(
            "q-turn-noise",
            proc("turn", seed=55),
            BASE.replace(effects=EffectsSettings(noise_sigma=6.0, jpeg_quality=35)),
        ),
        _more(
            "q-squat-tall-p10",
            proc("squat", height=1.95, seed=56),
            BASE.replace(camera=cam(pitch_deg=10, height=1.9, distance=4.6)),
        ),
        _more(
            "q-boxing-y-45",
            _capture("Boxing_Toes.bvh", 1.0),
            BASE.replace(camera=cam(yaw_deg=-45)),
        ),
        _more(
            "q-hops-vga",
            _capture("01_01.bvh", 2.0),
            BASE.replace(width=640, height=480, camera=cam(distance=5.5)),
        ),
        _more("q-walk-roll-y20", walk, BASE.replace(camera=cam(yaw_deg=20, roll_deg=-3.0))),
        _more(
            "q-march-blur-short",
            proc("march", height=1.6, seed=57),
            BASE.replace(effects=EffectsSettings(shutter=0.5)),
        ),
        _more(
            "q-wave-far-clut",
            proc("wave", seed=58),
            BASE.replace(camera=cam(distance=6.0), background="cluttered"),
        ),
        _more(
            "q-jacks-heavy-tung",
            proc("jacks", seed=59),
            BASE.replace(
                body=BodySettings(build=1.2), light=LightSettings(colour_cast=(1.0, 0.82, 0.58))
            ),
        ),
        _more(
            "r-march-vga-far",
            proc("march", seed=61),
            BASE.replace(width=640, height=480, camera=cam(distance=5.5)),
        ),
        _more(
            "r-wave-vga-far-clut",
            proc("wave", seed=62),
            BASE.replace(width=640, height=480, camera=cam(distance=5.0), background="cluttered"),
        ),
        _more(
            "r-punch-vga-far",
            proc("punch", seed=63),
            BASE.replace(width=640, height=480, camera=cam(distance=5.5)),
        ),
        _more(
            "r-jacks-roll-y30",
            proc("jacks", seed=64),
            BASE.replace(camera=cam(yaw_deg=30, roll_deg=5.0)),
        ),
        _more("r-kick-roll", proc("kick", seed=65), BASE.replace(camera=cam(roll_deg=-5.0))),
        _more(
            "r-squat-p20-alt",
            proc("squat", seed=66),
            BASE.replace(camera=cam(pitch_deg=20, height=2.3)),
            ALT_SUIT,
        ),
        _more(
            "r-turn-1080-dim",
            proc("turn", seed=67),
            BASE.replace(
                width=1920,
                height=1080,
                light=LightSettings(exposure=0.6, flicker_amp=0.1, flicker_hz=2.0),
            ),
        ),
        _more(
            "r-wave-near-blur",
            proc("wave", seed=68),
            BASE.replace(camera=cam(distance=3.2), effects=EffectsSettings(shutter=0.6)),
        ),
        _more(
            "r-boxing-clut",
            _capture("Boxing_Toes.bvh", 3.0),
            BASE.replace(background="cluttered"),
        ),
        _more(
            "r-walk-p15-noise",
            walk,
            BASE.replace(
                camera=cam(pitch_deg=15, height=2.0),
                effects=EffectsSettings(noise_sigma=7.0, jpeg_quality=30),
            ),
        ),
        _more(
            "r-march-tall-y-60",
            proc("march", height=1.95, seed=69),
            BASE.replace(camera=cam(yaw_deg=-60, distance=4.6)),
        ),
        _more(
            "r-jacks-short-clut",
            proc("jacks", height=1.55, seed=70),
            BASE.replace(background="cluttered", body=BodySettings(build=0.85)),
        ),
        _more(
            "t-wave-y45p20-dim",
            proc("wave", seed=71),
            BASE.replace(
                camera=cam(yaw_deg=45, pitch_deg=20, height=2.3),
                light=LightSettings(exposure=0.6, flicker_amp=0.1, flicker_hz=2.0),
            ),
        ),
        _more(
            "t-kick-1080-blur",
            proc("kick", seed=72),
            BASE.replace(width=1920, height=1080, effects=EffectsSettings(shutter=0.5)),
        ),
        _more(
            "t-boxing-alt-clut",
            _capture("Boxing_Toes.bvh", 5.0),
            BASE.replace(background="cluttered"),
            ALT_SUIT,
        ),
        _more(
            "t-hops-tall",
            _capture("01_01.bvh", 4.0),
            BASE.replace(camera=cam(distance=5.5), body=BodySettings(build=1.1)),
        ),
        _more("t-squat-near", proc("squat", seed=73), BASE.replace(camera=cam(distance=3.2))),
        _more(
            "t-kick-short-y30",
            proc("kick", height=1.55, seed=74),
            BASE.replace(camera=cam(yaw_deg=30)),
        ),
        _more(
            "t-wave-noise-roll",
            proc("wave", seed=75),
            BASE.replace(
                camera=cam(roll_deg=3.0),
                effects=EffectsSettings(noise_sigma=6.0, jpeg_quality=35),
            ),
        ),
        _more(
            "t-punch-1080-tung-y-45",
            proc("punch", seed=76),
            BASE.replace(
                width=1920,
                height=1080,
                camera=cam(yaw_deg=-45),
                light=LightSettings(colour_cast=(1.0, 0.8, 0.55)),
            ),
        ),
        _more(
            "t-hops-clut",
            _capture("01_01.bvh", 1.5),
            BASE.replace(camera=cam(distance=5.5), background="cluttered"),
        ),
        _more(
            "t-walk-dim-blur",
            walk,
            BASE.replace(
                light=LightSettings(exposure=0.6, flicker_amp=0.1, flicker_hz=1.5),
                effects=EffectsSettings(shutter=0.5),
            ),
        ),
        _more(
            "t-jacks-p15-far",
            proc("jacks", seed=77),
            BASE.replace(camera=cam(pitch_deg=15, height=2.0, distance=5.5)),
        ),
        _more(
            "t-march-alt-vga-clut",
            proc("march", seed=78),
            BASE.replace(width=640, height=480, background="cluttered"),
            ALT_SUIT,
        ),
    ]
)

#: Round five: every case in a cluttered room of its own (the rounds before share the render
#: seed, so every cluttered clip had the same posters), made after the bone tether
#: (``tbha_core.tether``) was tuned on that one room; two of them dance (CMU subject 131), a
#: motion no earlier case has.
PROBE.update(
    [
        _more(
            "u-boxing-clut-s21",
            _capture("Boxing_Toes.bvh", 8.0),
            BASE.replace(background="cluttered", seed=21),
        ),
        _more(
            "u-boxing-clut-y20-s22",
            _capture("Boxing_Toes.bvh", 12.0),
            BASE.replace(camera=cam(yaw_deg=20), background="cluttered", seed=22),
        ),
        _more(
            "u-punch-clut-s23",
            proc("punch", seed=81),
            BASE.replace(background="cluttered", seed=23),
        ),
        _more(
            "u-kick-clut-y-20-s24",
            proc("kick", seed=82),
            BASE.replace(camera=cam(yaw_deg=-20), background="cluttered", seed=24),
        ),
        _more(
            "u-wave-clut-p15-s25",
            proc("wave", seed=83),
            BASE.replace(camera=cam(pitch_deg=15, height=2.0), background="cluttered", seed=25),
        ),
        _more(
            "u-hops-clut-s26",
            _capture("01_01.bvh", 6.0),
            BASE.replace(camera=cam(distance=5.5), background="cluttered", seed=26),
        ),
        _more(
            "u-turn-clut-s27",
            proc("turn", seed=84),
            BASE.replace(background="cluttered", seed=27),
        ),
        _more(
            "u-march-clut-1080-s28",
            proc("march", seed=85),
            BASE.replace(width=1920, height=1080, background="cluttered", seed=28),
        ),
        _more("u-walk-clut-s29", walk, BASE.replace(background="cluttered", seed=29)),
        _more(
            "u-squat-clut-y30-s30",
            proc("squat", seed=86),
            BASE.replace(camera=cam(yaw_deg=30), background="cluttered", seed=30),
        ),
        _more(
            "u-dance-clut-s31",
            _capture("131_01.bvh", 1.0),
            BASE.replace(background="cluttered", seed=31),
        ),
        _more(
            "u-dance-clut-dim-s32",
            _capture("131_03.bvh", 2.0),
            BASE.replace(
                light=LightSettings(exposure=0.6, flicker_amp=0.1, flicker_hz=2.0),
                background="cluttered",
                seed=32,
            ),
        ),
    ]
)
