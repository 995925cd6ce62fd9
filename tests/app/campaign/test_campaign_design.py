"""Campaign designs (core/campaign_design.py) and campaign files (app/campaign/spec.py)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orbitscan.app.campaign import load_campaign, parse_campaign
from orbitscan.app.campaign.engine import replay_command, submission_order
from orbitscan.core.campaign_design import (
    ARRAYS,
    full_factorial,
    is_orthogonal,
    orthogonal_array,
    orthogonal_design,
    random_design,
)
from orbitscan.sim.scene import parse_scene

CAMPAIGNS = Path(__file__).resolve().parents[3] / "benchmarks" / "campaigns"


@pytest.mark.parametrize("name", list(ARRAYS))
def test_every_standard_array_is_orthogonal_and_of_its_size(name):
    a = orthogonal_array(name)
    spec = ARRAYS[name]
    assert a.shape == (spec.runs, spec.columns)
    assert set(np.unique(a)) == set(range(spec.levels))
    assert is_orthogonal(a)
    # no two runs alike, no column constant
    assert len({tuple(r) for r in a}) == spec.runs


def test_orthogonality_check_can_fail():
    a = orthogonal_array("L9").copy()
    a[0, 1], a[1, 1] = a[1, 1], a[0, 1]  # swap two levels in one column: pairs unbalanced
    assert not is_orthogonal(a)


@settings(max_examples=40, deadline=None)
@given(levels=st.sampled_from([2, 3]), n=st.integers(1, 13), data=st.data())
def test_orthogonal_design_balances_every_pair(levels, n, data):
    cap = max(a.columns for a in ARRAYS.values() if a.levels == levels)
    n = min(n, cap)
    constants = data.draw(st.lists(st.integers(0, n), max_size=3))
    counts = [levels] * n
    for pos in sorted(constants, reverse=True):
        counts.insert(pos, 1)
    name, runs = orthogonal_design(counts)
    table = np.array(runs)
    varied = [i for i, c in enumerate(counts) if c > 1]
    assert ARRAYS[name].levels == levels
    assert np.all(table[:, [i for i, c in enumerate(counts) if c == 1]] == 0)
    if len(varied) >= 2:
        assert is_orthogonal(table[:, varied])
    # the smallest array that holds them
    smaller = [a for a in ARRAYS.values() if a.levels == levels and a.runs < ARRAYS[name].runs]
    assert all(a.columns < len(varied) for a in smaller)


@settings(max_examples=30, deadline=None)
@given(counts=st.lists(st.integers(1, 4), min_size=1, max_size=4), seed=st.integers(0, 10**6))
def test_random_draws_are_distinct_seeded_and_in_range(counts, seed):
    total = math.prod(counts)
    draws = max(1, total // 2)
    runs = random_design(counts, draws, seed)
    assert runs == random_design(counts, draws, seed)
    assert len(set(runs)) == draws
    assert set(runs) <= set(full_factorial(counts))


def test_full_factorial_and_refusals():
    assert len(full_factorial([3, 2, 2])) == 12
    assert full_factorial([1]) == [(0,)]
    with pytest.raises(ValueError, match="same number of levels"):
        orthogonal_design([2, 3])
    with pytest.raises(ValueError, match="L4 holds up to 3"):
        orthogonal_design([2] * 4, "L4")
    with pytest.raises(ValueError, match="accepted: L4"):
        orthogonal_design([2, 2], "L5")
    with pytest.raises(ValueError, match="draws 5"):
        random_design([2, 2], 5, seed=0)


BASE = """
name = "t"
seeds = [3, 4]
[fly]
shots = 8
"""


def test_full_campaign_expands_levels_seeds_and_scenes(tmp_path):
    c = parse_campaign(BASE + """
[scenes.ellipse12]
markers = { layout = "ellipse", semi_axes_m = [2.5, 1.9], count = 12 }
[factors]
scene = ["default", "ellipse12", "tower"]
marker_colour = ["red", "#10ff20"]
wind_speed_m_s = [4.0]
gust_ratio = [0.5]
fault = ["none", "blur-photo@2 dark-photo@3"]
"mission.k_p" = [0.6]
[linked.marker_colour.red]
shots = 12
""")  # fmt: skip
    assert c.design == "full" and len(c.missions) == 3 * 2 * 2 * 2
    assert len({m.mission_id for m in c.missions}) == len(c.missions)
    m = next(
        m for m in c.missions
        if m.levels["scene"] == "ellipse12" and m.levels["marker_colour"] == "red"
        and m.faults and m.seed == 4
    )  # fmt: skip
    scene = parse_scene(m.scene_toml)
    assert scene.markers.count == 12 and scene.markers.layout == "ellipse"
    assert scene.marker_rgb == (200, 25, 30)
    assert scene.wind.speed_m_s == 4.0 and scene.wind.gust_std_m_s == 2.0
    assert m.fly["shots"] == 12 and m.fly["mission"] == {"k_p": 0.6}
    assert m.faults == ("blur-photo@2", "dark-photo@3")
    other = next(m for m in c.missions if m.levels["marker_colour"] == "#10ff20")
    assert parse_scene(other.scene_toml).marker_rgb == (16, 255, 32)
    assert other.fly["shots"] == 8
    tower = next(m for m in c.missions if m.levels["scene"] == "tower")
    assert parse_scene(tower.scene_toml).object.kind == "tower"
    # the replay command names the mission's inputs, seed and faults
    cmd = replay_command(tmp_path, m)
    assert cmd.startswith("orbitscan fly --config ") and f"--seed {m.seed}" in cmd
    assert "--fault blur-photo@2 --fault dark-photo@3" in cmd
    # the same file gives the same ids (stable hash of levels and seed)
    again = parse_campaign(c.text)
    assert [x.mission_id for x in again.missions] == [x.mission_id for x in c.missions]
    assert again.fingerprint() == c.fingerprint()


def test_orthogonal_crossed_and_random_designs():
    c = parse_campaign(BASE + """
[factors]
wind_speed_m_s = [0.0, 3.0, 6.0]
sun_elevation_deg = [65.0, 15.0, 25.0]
scene = ["default", "windy", "tower"]
controller = ["servo", "paper"]
[design]
kind = "orthogonal"
crossed = ["controller"]
""")  # fmt: skip
    assert c.design == "L9" and len(c.missions) == 9 * 2 * 2
    per_controller = {}
    for m in c.missions:
        per_controller.setdefault(m.levels["controller"], set()).add(
            (m.levels["wind_speed_m_s"], m.levels["sun_elevation_deg"])
        )
    # every wind x sun pair once per controller (the L9's columns are orthogonal)
    pairs = set(itertools.product([0.0, 3.0, 6.0], [65.0, 15.0, 25.0]))
    assert per_controller == {"servo": pairs, "paper": pairs}
    r = parse_campaign(BASE + """
[factors]
shots = [8, 12, 16]
analysis_latency_s = [0.0, 1.0]
[design]
kind = "random"
draws = 4
seed = 7
""")  # fmt: skip
    assert r.design == "random" and len(r.missions) == 4 * 2
    assert len({tuple(m.levels.values()) for m in r.missions}) == 4


def test_shipped_campaigns_load():
    sizes = {"smoke": 4, "throughput": 16, "l9_controllers": 180}
    for name, n in sizes.items():
        c = load_campaign(CAMPAIGNS / f"{name}.toml")
        assert len(c.missions) == n, name
    l9 = load_campaign(CAMPAIGNS / "l9_controllers.toml")
    assert l9.design == "L9"
    assert not l9.mission_report  # the default: the campaign's report, no page per mission
    assert parse_campaign("mission_report = true\n").mission_report
    assert {m.levels["controller"] for m in l9.missions} == {"servo", "paper"}
    assert len({m.seed for m in l9.missions}) == 10


def test_missions_go_to_ray_seed_by_seed():
    # the file lists a run's seeds together; Ray gets every run of the first seed first, so a
    # campaign stopped early keeps whole replicates of the design
    c = parse_campaign("seeds = [7, 2, 5]\n[factors]\nwind_speed_m_s = [0.0, 3.0]\n")
    assert [m.seed for m in c.missions] == [7, 2, 5, 7, 2, 5]
    order = submission_order(c.missions)
    assert [m.seed for m in order] == [7, 7, 2, 2, 5, 5]
    assert [m.levels["wind_speed_m_s"] for m in order[:2]] == [0.0, 3.0]
    assert sorted(m.index for m in order) == list(range(6))


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("name = 't'\n[factors\n", "not valid TOML"),
        ("[factors]\ncolour = ['red']\n", "unknown factor 'colour'; accepted: scene"),
        ("[factors]\ncontroller = ['pid']\n", "controller"),
        ("[factors]\nwind_speed_m_s = ['calm']\n", "accepted a number"),
        ("[factors]\nwind_speed_m_s = [99.0]\n", "mission 0 (wind_speed_m_s=99.0)"),
        ("[factors]\nscene = ['nowhere']\n", "scene 'nowhere'"),
        ("[factors]\nmarker_colour = ['teal']\n", "accepted: red, orange or #rrggbb"),
        ("[factors]\nfault = ['smoke@3']\n", "unknown fault kind"),
        ("[factors]\nshots = [8, 8]\n", "distinct levels"),
        ("[fly]\nseed = 3\n", "the campaign sets those itself"),
        ("[fly]\nshots = 1\n", "shots"),
        ("[design]\nkind = 'taguchi'\n", "design.kind"),
        ("[design]\nkind = 'random'\n", "needs draws"),
        ("[factors]\nshots = [8, 12]\nmarker_count = [6, 8, 10]\n[design]\nkind = 'orthogonal'\n",
         "same number of levels"),
        ("[linked.shots.8]\nshots = 9\n", "not a factor"),
        ("seeds = 0\n", "seeds"),
        ("surprise = 1\n", "surprise"),
        ("mission_report = 'yes'\n", "mission_report"),
    ],
)  # fmt: skip
def test_bad_campaign_files_name_what_is_wrong(text, needle):
    with pytest.raises(ValueError, match=None) as info:
        parse_campaign(text, source="c.toml")
    message = str(info.value)
    assert message.startswith("campaign file c.toml") and needle in message, message
    assert "\n" not in message
