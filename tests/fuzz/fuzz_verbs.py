"""What the fuzz suite knows of each verb: valid values, which options name files, and the
command lines drawn from the click command itself (typer.main.get_command), so an option added
to a verb is fuzzed without touching this file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import typer
from fuzz_inputs import (
    HOSTILE_INTS,
    HOSTILE_NUMBERS,
    HOSTILE_TEXT,
    INPUT_KINDS,
    OUTPUT_KINDS,
    FileSpec,
    file_specs,
    is_non_finite,
    text_values,
)
from hypothesis import strategies as st
from typer._click import core as click_core
from typer.core import TyperArgument, TyperOption

from orbitscan.cli import app

__all__ = [
    "BASELINES",
    "VERBS",
    "WARM_UPS",
    "Drawn",
    "Verb",
    "all_verb_paths",
    "argv_tokens",
    "click_command",
    "option_key",
]

Token = str | FileSpec


@dataclass(frozen=True)
class Verb:
    """One verb as the fuzz sees it.

    ``valid``: good values per option (the key is the option's longest name, or the argument's
    name); an option with none is left out unless drawn as hostile. ``files``: the file kind of
    each option that names a file or folder (fuzz_inputs.INPUT_KINDS / OUTPUT_KINDS).
    ``hostile``: a verb's own hostile pool for an option, where the generic one would run for
    ever (sitl --duration 0 runs until Ctrl-C). ``always``: options never left out.
    ``numeric``: string options that hold numbers (NaN there must be refused like anywhere).
    ``one_of`` / ``at_most_one``: groups of options of which a valid command line gives exactly
    one / at most one; ``requires``: the options an option needs beside it. (Hostile draws
    ignore all three: a conflict must be refused cleanly too.)
    """

    path: tuple[str, ...]
    valid: Mapping[str, Sequence[str]] = field(default_factory=dict)
    files: Mapping[str, str] = field(default_factory=dict)
    hostile: Mapping[str, Sequence[str]] = field(default_factory=dict)
    always: frozenset[str] = frozenset()
    numeric: frozenset[str] = frozenset()
    one_of: tuple[tuple[str, ...], ...] = ()
    at_most_one: tuple[tuple[str, ...], ...] = ()
    requires: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    exit_1_ok: bool = False  # the verb documents exit 1 for a negative result
    baseline_rc: int = 0  # what the baseline command line gives
    error_lines: int | None = 1  # None: one error line per bad input file
    weight: float = 1.0  # share of the profile's examples (slow verbs get fewer)

    @property
    def name(self) -> str:
        return " ".join(self.path)


_SCENES = ("default", "tower", "building")
_CAMERAS = ("phantom4", "mavic3e", "fuzzcam")
# Loopback ports no autopilot sends to (14540 may be another test's SITL): the mission verbs'
# refusal is all the fuzz can reach without one.
_NO_AUTOPILOT = ("udpin://127.0.0.1:47001", "tcpout://127.0.0.1:1")
_MISSION_HOSTILE = {
    # never a real address, and no timeout a valid value would wait out for minutes
    "--connect": (*HOSTILE_TEXT, "udpin://", "udpin://999.1.1.1:1", "tcpout://127.0.0.1:99999",
                  "udp://127.0.0.1:-1", "serial://"),
    "--timeout": ("nan", "inf", "-inf", "-1", "0", "0.4", "601", "1e9", "1e300", "", "abc"),
}  # fmt: skip


def _mission_verb(name: str, *, files: Mapping[str, str]) -> Verb:
    camera = {"--camera": _CAMERAS[:2]} if "--run" in files else {}
    return Verb(
        ("mission", name),
        valid={"--connect": _NO_AUTOPILOT, "--timeout": ("0.5",), **camera},
        files=files,
        hostile=_MISSION_HOSTILE,
        always=frozenset({"--timeout"}),
        baseline_rc=2,  # no autopilot answers: refused in one line
        weight=0.2,  # each example waits for the autopilot (about 2 s)
    )


# Loopback ports nothing listens on: a campaign is refused there before Ray starts (a valid
# command line without --address would start Ray and fly missions for minutes).
_NO_RAY = ("127.0.0.1:1", "ray://127.0.0.1:1")
_CAMPAIGN_HOSTILE = {
    # never a real host name (no DNS lookup) and never a cluster that answers
    "--address": (*HOSTILE_TEXT, "ray://", "127.0.0.1:0", "localhost:99999", "[::1]:1",
                  "ray://127.0.0.1:-1", "999.1.1.1:1", "http://127.0.0.1:1"),
}  # fmt: skip


def _campaign_verbs() -> tuple[Verb, ...]:
    common = dict(hostile=_CAMPAIGN_HOSTILE, always=frozenset({"--address"}), baseline_rc=2)
    return (
        Verb(
            ("campaign", "run"),
            valid={"--address": _NO_RAY, "--images": ("none", "low", "full")},
            files={"file": "campaign_toml", "--out": "dir_out"},
            **common,  # type: ignore[arg-type]
        ),
        Verb(
            ("campaign", "reconstruct"),
            valid={"--address": _NO_RAY, "--quality": ("draft", "normal")},
            files={"runs": "run", "--out": "dir_out"},
            **common,  # type: ignore[arg-type]
        ),
        # no results table among the fuzz's file kinds: a folder without one is refused
        Verb(
            ("campaign", "report"),
            files={"results": "dir_out", "--out": "dir_out"},
            baseline_rc=2,
        ),
    )


VERBS: tuple[Verb, ...] = (
    Verb(("cameras",), files={"--file": "camera_toml"}),
    Verb(
        ("calibrate",),
        valid={"--point": ("80,60", "40,30"), "--box": ("60,40,40,40",)},
        files={"reference": "png", "--output": "toml_out"},
        numeric=frozenset({"--point", "--box"}),
        at_most_one=(("--point", "--box"),),
    ),
    Verb(
        ("detect",),
        valid={
            "--method": ("default", "paper"),
            "--min-radius": ("4", "6"),
            "--max-radius": ("400", "40"),
        },
        files={"images": "png", "--calibration": "calibration_toml", "--overlay": "dir_out"},
        error_lines=None,
    ),
    Verb(
        ("fly",),
        valid={
            "--scene": _SCENES,
            "--controller": ("paper", "servo"),
            "--levels": ("1", "2"),
            "--shots": ("8", "48"),
            "--step-deg": ("10",),
            "--side-overlap": ("0.6",),
            "--analysis-latency": ("0", "0.5"),
            "--seed": ("0", "7"),
            "--detector": ("default", "paper", "truth"),
            "--images": ("full", "low", "none"),
            "--connect": ("udpin://127.0.0.1:14540",),
            "--video": ("http://127.0.0.1:1/video.mjpg",),
        },
        files={
            "--scene": "scene_toml",
            "--config": "fly_toml",
            "--calibration": "calibration_toml",
            "--out": "dir_out",
        },
        at_most_one=(("--shots", "--step-deg", "--side-overlap"),),
        requires={
            "--video": ("--connect",),
            "--stills-from-video": ("--connect",),
            "--force": ("--connect",),
            "--system-id": ("--connect",),
            "--geofence": ("--connect",),
        },
    ),
    Verb(
        ("reconstruct",),
        valid={
            "--matcher": ("sequential", "exhaustive"),
            "--max-image-size": ("0", "64"),
            "--max-features": ("300",),
            "--overlap": ("2", "3"),
            "--max-point-error": ("1", "2"),
            "--min-tri-angle": ("15", "5"),
            "--min-track-length": ("3", "2"),
        },
        files={"run": "run"},
        always=frozenset({"--max-features"}),
        exit_1_ok=True,
        weight=0.6,
    ),
    Verb(
        ("avoid",),
        valid={
            "--start": ("5,5,10",),
            "--goal": ("55,55,10", "50,20,15"),
            "--planner": ("default", "apf", "aco", "rrt"),
            "--margin": ("3m", "2"),
            "--camera": _CAMERAS[:2],
            "--max-gsd": ("3cm",),
            "--max-blur-px": ("1",),
            "--speed": ("8", "3"),
        },
        files={
            "--world": "world_toml",
            "--movingai": "map",
            "--scen": "scen",
            "--plot": "png_out",
            "--export": "export_out",
        },
        numeric=frozenset({"--start", "--goal", "--margin", "--max-gsd"}),
        one_of=(("--world", "--movingai"),),
        requires={
            "--world": ("--start", "--goal"),
            "--movingai": ("--scen",),
            "--scen": ("--movingai",),
        },
        exit_1_ok=True,
    ),
    Verb(
        ("dashboard",),
        valid={
            "--scene": _SCENES,
            "--host": ("127.0.0.1", "localhost"),
            "--port": ("18765", "28765"),  # only bound to see it is free (the server is a stub)
            "--controller": ("paper", "servo"),
            "--shots": ("8", "48"),
            "--seed": ("0", "3"),
        },
        files={"--scene": "scene_toml", "--config": "fly_toml", "--out": "dir_out"},
        # Never a real address: the CLI would bind it (the fuzz binds loopback only).
        hostile={"--host": (*HOSTILE_TEXT, "999.1.1.1", "127.0.0.256", "::1", "localhost ")},
        always=frozenset({"--port"}),
    ),
    Verb(
        ("sitl",),
        valid={
            "--scene": _SCENES,
            "--port": ("14999", "14540"),
            "--host": ("127.0.0.1", "localhost"),
            "--seed": ("0", "5"),
            "--video-port": ("0",),
            "--duration": ("0.05", "0.01"),
            # always small stills: the camera's 4000x3000 still renderer (sitl/stills.py, made
            # at start) holds ~1.2 GB by design, over the fuzz's 1 GiB budget for bad input
            "--still-size": ("640x480", "320x240"),
        },
        files={"--scene": "scene_toml"},
        hostile={
            "--host": (*HOSTILE_TEXT, "999.1.1.1", "127.0.0.256", "::1", "localhost "),
            # no 0 (runs until Ctrl-C) and no long valid durations
            "--duration": ("nan", "inf", "-inf", "-1", "1e-9", "1e9", "1e300", "", "abc", "0.05s"),
            # loopback only, so any port is harmless; no 0 for --port (refused anyway)
            "--video-port": ("-1", "65536", "1e9", "abc", "", "99999999999999999999"),
        },
        always=frozenset({"--duration", "--host", "--still-size"}),
        weight=0.5,
    ),
    Verb(
        ("track",),
        valid={
            "--scene": _SCENES,
            "--route": ("short", "block", "uturn"),
            "--height": ("30", "20"),
            "--speed": ("8", "4"),
            "--mode": ("follow", "standoff"),
            "--standoff": ("20",),
            "--seed": ("0", "4"),
            "--video": ("640x480", "320x240"),
            "--connect": ("udpin://127.0.0.1:14540",),
            "--video-url": ("http://127.0.0.1:1/video.mjpg",),
            "--force": ("failsafe-link", "camera,gimbal"),
            "--system-id": ("1",),
        },
        files={"--scene": "scene_toml", "--route": "route_toml", "--out": "dir_out"},
        numeric=frozenset({"--video"}),
        requires={
            "--standoff": ("--mode",),
            "--video-url": ("--connect",),
            "--stills-from-video": ("--connect",),
            "--force": ("--connect",),
            "--system-id": ("--connect",),
            "--geofence": ("--connect",),
        },
    ),
    Verb(
        ("pose",),
        valid={"--camera": ("phantom4",)},
        files={"--points": "points_csv", "--lines": "lines_csv", "--camera-file": "camera_toml"},
        always=frozenset({"--camera"}),
        one_of=(("--points", "--lines"),),
    ),
    Verb(
        ("pose", "relative"),
        valid={"--camera": ("phantom4", "fuzzcam")},
        files={"image_a": "png", "image_b": "png", "--camera-file": "camera_toml"},
        requires={"--camera": ("--camera-file",)},
        baseline_rc=2,  # two views of one plane: refused as ambiguous, cleanly
    ),
    Verb(
        ("plan", "height"),
        valid={
            "--camera": _CAMERAS,
            "--gsd": ("4.273mm", "2cm", "1.5cm"),
            "--gsd-min": ("1cm",),
            "--ceiling": ("120", "60"),
            "--obstacle-height": ("0", "10"),
            "--clearance": ("5",),
            "--relief": ("0", "3"),
            "--slope-deg": ("0", "10"),
            "--horizontal": ("0", "20"),
            "--pitch-deg": ("45", "30"),
            "--route": ("fixed", "sloped", "surround"),
            "--front-overlap": ("0.75", "80"),
            "--side-overlap": ("0.65",),
            "--exposure": ("0.001",),
            "--blur-px": ("1",),
        },
        files={"--cameras": "camera_toml"},
        numeric=frozenset({"--gsd", "--gsd-min"}),
    ),
    Verb(
        ("plan", "angle"),
        valid={
            "--camera": _CAMERAS,
            "--height": ("30", "10"),
            "--speed": ("5",),
            "--near": ("0", "20"),
            "--far": ("30", "60"),
            "--width": ("10", "20"),
            "--exposure": ("0.001",),
            "--blur-px": ("1",),
        },
        files={"--cameras": "camera_toml", "--plot": "png_out"},
    ),
    Verb(
        ("plan", "orbit"),
        valid={
            "--camera": _CAMERAS,
            "--center": ("45.47,9.19",),
            "--radius": ("4", "20"),
            "--semi-minor": ("3",),
            "--rotation-deg": ("0", "30"),
            "--object-height": ("3.5", "0"),
            "--gsd": ("2mm", "1cm"),
            "--standoff": ("10",),
            "--altitude": ("20",),
            "--levels": ("1", "2", "auto"),
            "--vertical-overlap": ("0.6",),
            "--angle-step-deg": ("10", "30"),
            "--side-overlap": ("0.7",),
            "--heading": ("yaw", "roi"),
            "--gimbal-cmd": ("205", "1000"),
            "--finish": ("rtl", "land"),
        },
        files={
            "--polygon": "polygon_geojson",
            "--export": "export_out",
            "--plot": "png_out",
            "--cameras": "camera_toml",
        },
        numeric=frozenset({"--center", "--gsd", "--levels"}),
        one_of=(("--center", "--polygon"), ("--gsd", "--standoff")),
    ),
    Verb(
        ("plan", "survey"),
        valid={
            "--camera": _CAMERAS,
            "--center": ("45.47,9.19",),
            "--gsd": ("2cm", "5cm"),
            "--altitude": ("60",),
            "--front-overlap": ("0.75",),
            "--side-overlap": ("0.65",),
            "--angle-deg": ("0", "30"),
            "--turnaround": ("10",),
            "--ceiling": ("120",),
            "--blur-px": ("1",),
            "--finish": ("rtl", "land"),
        },
        files={
            "--polygon": "polygon_geojson",
            "--export": "export_out",
            "--plot": "png_out",
            "--cameras": "camera_toml",
        },
        numeric=frozenset({"--center", "--gsd"}),
        one_of=(("--gsd", "--altitude"),),
    ),
    Verb(
        ("plan", "markers"),
        valid={
            "--camera": _CAMERAS,
            "--center": ("45.47,9.19",),
            "--radius": ("4", "20"),
            "--semi-minor": ("3",),
            "--rotation-deg": ("0", "30"),
            "--standoff": ("10", "20"),
            "--height": ("6", "15"),
            "--gimbal-pitch": ("-30", "-60"),
            "--detect-width": ("640", "1280"),
            "--angle-step-deg": ("10", "30"),
            "--colours": ("orange", "orange,blue"),
        },
        files={
            "--polygon": "polygon_geojson",
            "--ground": "png",
            "--export": "export_out",
            "--plot": "png_out",
            "--cameras": "camera_toml",
        },
        numeric=frozenset({"--center"}),
        one_of=(("--center", "--polygon"),),
        requires={"--semi-minor": ("--radius",)},
    ),
    _mission_verb("upload", files={"plan": "plan"}),
    _mission_verb("start", files={"plan": "plan", "--run": "dir_out"}),
    _mission_verb("status", files={"--run": "dir_out"}),
    _mission_verb("download", files={"plan": "export_out"}),
    Verb(
        ("sim", "preview"),
        valid={"--width": ("160", "200")},
        files={"scene_file": "scene_toml", "--out": "png_out"},
        always=frozenset({"--width", "--out"}),
        weight=0.4,
    ),
    Verb(("sim", "scenes")),
    *_campaign_verbs(),
)


def _f(kind: str) -> FileSpec:
    return FileSpec(kind, "fresh" if kind in OUTPUT_KINDS else "valid")


# A valid command line of every verb (run first, outside the time budget: it also warms up
# numba, OpenGL and COLMAP); it must give exit 0 (1 where the verb documents it).
BASELINES: Mapping[str, tuple[Token, ...]] = {
    "cameras": ("--json", "--file", _f("camera_toml")),
    "calibrate": (_f("png"), "-o", _f("toml_out"), "--json"),
    "detect": (_f("png"), "--calibration", _f("calibration_toml"), "--json"),
    "fly": ("--shots", "8", "--json", "--out", _f("dir_out")),
    "reconstruct": (_f("run"), "--json", "--max-features", "300"),
    "avoid": ("--world", _f("world_toml"), "--start", "5,5,10", "--goal", "55,55,10", "--json"),
    "dashboard": ("--port", "18765", "--out", _f("dir_out")),
    "sitl": ("--duration", "0.05", "--still-size", "640x480"),
    "track": ("--route", "short", "--json", "--out", _f("dir_out")),
    "pose": ("--camera", "phantom4", "--points", _f("points_csv"), "--json"),
    "pose relative": (_f("png"), _f("jpeg"), "--camera", "phantom4", "--json"),
    "plan height": ("--camera", "phantom4", "--gsd", "4.273mm", "--json"),
    "plan angle": ("--camera", "phantom4", "--height", "30", "--json"),
    "plan orbit": (
        "--camera",
        "phantom4",
        "--center",
        "45.47,9.19",
        "--radius",
        "4",
        "--gsd",
        "2mm",
    ),
    "plan survey": ("--camera", "phantom4", "--polygon", _f("polygon_geojson"), "--gsd", "2cm"),
    "plan markers": (
        "--camera",
        "phantom4",
        "--center",
        "45.47,9.19",
        "--radius",
        "4",
        "--standoff",
        "10",
        "--height",
        "6",
        "--gimbal-pitch",
        "-30",
        "--json",
    ),
    **{
        f"mission {name}": (
            *(() if name == "status" else (_f("export_out" if name == "download" else "plan"),)),
            "--connect",
            "udpin://127.0.0.1:47001",
            "--timeout",
            "0.5",
            "--json",
        )
        for name in ("upload", "start", "status", "download")
    },
    "sim preview": ("-o", _f("png_out"), "--width", "160", "--json"),
    "sim scenes": ("--json",),
    "campaign run": (_f("campaign_toml"), "--out", _f("dir_out"), "--address", _NO_RAY[0]),
    "campaign reconstruct": (_f("run"), "--out", _f("dir_out"), "--address", _NO_RAY[0]),
    "campaign report": (_f("dir_out"),),
}


# More valid command lines run before the fuzz, outside the time budget: code paths the baseline
# does not take that compile on their first call (numba kernels of the paper detector).
WARM_UPS: Mapping[str, tuple[tuple[Token, ...], ...]] = {
    "detect": ((_f("png"), "--calibration", _f("calibration_toml"), "--method", "paper"),),
}


def click_command(path: Sequence[str]) -> click_core.Command:
    cmd = typer.main.get_command(app)
    for name in path:
        cmd = cmd.commands[name]  # type: ignore[attr-defined]
    return cmd


def all_verb_paths() -> set[tuple[str, ...]]:
    """Every leaf command of the CLI."""
    out: set[tuple[str, ...]] = set()

    def walk(cmd: click_core.Command, path: tuple[str, ...]) -> None:
        subs = getattr(cmd, "commands", None)
        if not subs or (path and getattr(cmd, "invoke_without_command", False)):
            out.add(path)  # a command, or a group that is a command of its own too (pose)
        for name, sub in (subs or {}).items():
            walk(sub, (*path, name))

    walk(typer.main.get_command(app), ())
    return out


def option_key(p: click_core.Parameter) -> str:
    if isinstance(p, TyperArgument):
        return p.name or "arg"
    return max(p.opts, key=len)


def _type_name(p: click_core.Parameter) -> str:
    ann = p.type_descriptor.annotation  # type: ignore[attr-defined]
    text = getattr(ann, "__name__", None) or str(ann)
    return text.replace("pathlib.", "").lower()


def _hostile(verb: Verb, p: click_core.Parameter, key: str) -> st.SearchStrategy[Token]:
    if key in verb.hostile:
        return st.sampled_from(tuple(verb.hostile[key]))
    kind = verb.files.get(key)
    t = _type_name(p)
    if "path" in t:
        return file_specs(kind or "png")
    if t == "float":
        return st.one_of(
            st.sampled_from(HOSTILE_NUMBERS),
            st.floats().map(repr),
            st.integers(-(10**7), 10**7).map(str),
        )
    if t == "int":
        return st.one_of(st.sampled_from(HOSTILE_INTS), st.integers(-(2**70), 2**70).map(str))
    pools: list[st.SearchStrategy[Token]] = [
        st.sampled_from(HOSTILE_TEXT + HOSTILE_NUMBERS),
        text_values(),
    ]
    if kind is not None:  # a string option that also takes a file (--scene)
        pools.append(file_specs(kind))
    return st.one_of(*pools)


def _valid(verb: Verb, p: click_core.Parameter, key: str) -> st.SearchStrategy[Token] | None:
    options: list[st.SearchStrategy[Token]] = []
    if key in verb.valid:
        options.append(st.sampled_from(tuple(verb.valid[key])))
    kind = verb.files.get(key)
    if kind is not None:
        variant = "fresh" if kind in OUTPUT_KINDS else "valid"
        assert kind in OUTPUT_KINDS or kind in INPUT_KINDS, kind
        options.append(st.builds(FileSpec, kind=st.just(kind), variant=st.just(variant)))
    return st.one_of(*options) if options else None


@dataclass(frozen=True)
class Drawn:
    """One drawn command line: the tokens (files still as specs) and whether a NaN or an
    infinity was given where a number is expected (then exit 0 would be a lie)."""

    tokens: tuple[Token, ...]
    non_finite: tuple[str, ...] = ()


def _included(draw: st.DrawFn, verb: Verb, keys: Sequence[str], needed: set[str]) -> set[str]:
    """Which options a drawn command line gives a valid value: the needed ones, a coin toss for
    the rest, exactly one of each ``one_of`` group, at most one of each ``at_most_one`` group,
    and whatever an included option ``requires``."""
    chosen = {k for k in keys if k in needed or draw(st.booleans())}
    for group, exactly in [(g, True) for g in verb.one_of] + [(g, False) for g in verb.at_most_one]:
        members = [k for k in group if k in keys]
        if not members:
            continue
        pick = draw(st.sampled_from(members if exactly else [*members, None]))
        chosen -= set(members)
        if pick is not None:
            chosen.add(pick)
    for key in sorted(chosen):
        chosen.update(k for k in verb.requires.get(key, ()) if k in keys)
    return chosen


@st.composite
def argv_tokens(draw: st.DrawFn, verb: Verb) -> Drawn:
    """A command line for ``verb``: mostly valid values, with up to three hostile ones."""
    cmd = click_command(verb.path)
    params = [p for p in cmd.params if p.name != "help"]
    keys = [option_key(p) for p in params]
    hostile_keys = draw(st.sets(st.sampled_from(keys), max_size=3)) if keys else set()
    needed = {k for p, k in zip(params, keys, strict=True) if p.required} | set(verb.always)
    included = _included(draw, verb, keys, needed) | hostile_keys
    tokens: list[Token] = list(verb.path)
    non_finite: list[str] = []
    for p, key in zip(params, keys, strict=True):
        if key not in included:
            continue
        if getattr(p, "is_flag", False):
            tokens.append(draw(st.sampled_from([*p.opts, *p.secondary_opts])))
            continue
        if key in hostile_keys:
            strategy: st.SearchStrategy[Token] | None = _hostile(verb, p, key)
        else:
            strategy = _valid(verb, p, key)
            if strategy is None:
                continue
        n = draw(st.integers(1, 3)) if p.nargs == -1 else 1
        for v in [draw(strategy) for _ in range(n)]:
            if isinstance(p, TyperOption):
                tokens.append(key)
            tokens.append(v)
            numeric = _type_name(p) in ("float", "int") or key in verb.numeric
            if isinstance(v, str) and numeric and is_non_finite(v):
                non_finite.append(f"{key} {v}")
    return Drawn(tuple(tokens), tuple(non_finite))
