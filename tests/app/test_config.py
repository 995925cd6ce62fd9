"""The fly configuration: TOML file + flags -> validated FlyConfig -> nested MissionParams."""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from orbitscan.app.config import (
    MissionModel,
    flat_mission_fields,
    load_fly_config,
    mission_params,
    mission_params_from_flat,
    write_config,
)
from orbitscan.core.mission import MissionParams, PaperParams


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "fly.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_degrees_in_the_file_are_radians_in_the_params(tmp_path):
    path = write(
        tmp_path,
        """
        controller = "paper"
        shots = 100
        [mission]
        alpha_min_deg = 3.0
        overlap_deg = 15.0
        paper_confirm_deg = 9.0
        search_rate_deg_s = 20.0
        yaw_opt_deg_s = 12.0
        odometry_sigma_yaw_deg = 0.3
        battery_reserve = 0.3
        """,
    )
    p = mission_params(load_fly_config(path), marker_radius_m=0.1)
    assert p.controller == "paper" and p.shots_per_round == 100
    assert p.paper.alpha_min == pytest.approx(math.radians(3.0), rel=1e-12)
    assert p.overlap == pytest.approx(math.radians(15.0), rel=1e-12)
    assert p.paper.paper_confirm == pytest.approx(math.radians(9.0), rel=1e-12)
    assert p.safety.search_rate == pytest.approx(math.radians(20.0), rel=1e-12)
    assert p.paper.yaw_opt == pytest.approx(math.radians(12.0), rel=1e-12)
    assert p.odometry.odometry_sigma_yaw == pytest.approx(math.radians(0.3), rel=1e-12)
    assert p.safety.battery_reserve == 0.3 and p.marker_radius_m == 0.1
    # what the file does not give keeps the tuned default
    assert p.paper.k_p == PaperParams().k_p and p.servo == MissionParams().servo


def _changed(value: Any) -> Any:
    """A value other than ``value`` inside every [mission] key's range."""
    if isinstance(value, bool):
        return not value
    if value is None:
        return 0.5
    if isinstance(value, str):
        return "none" if value != "none" else "arc"
    if isinstance(value, int):
        return max(1, value // 2)
    return 0.5 * value


def test_every_mission_key_reaches_a_field_of_its_own():
    defaults = MissionModel.model_validate({}).model_dump()
    given = {key: _changed(value) for key, value in defaults.items()}
    p = mission_params(load_fly_config(mission=given))
    before = flat_mission_fields(MissionParams())
    after = flat_mission_fields(p)
    changed = {name for name in before if before[name] != after[name]}
    assert len(changed) == len(given)  # no key lost, no two keys on one field
    assert p.paper.shift_yaw == "none" and p.paper.learn_shift is True
    assert p.paper.scatter_rate == 0.1  # the file's paper_scatter_rate
    assert p.climb.layer_step_m == 0.5 and p.safety.lost_timeout_s == 12.5


def test_unknown_keys_are_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match=r"mission\.alpha_mn_deg: Extra inputs"):
        load_fly_config(write(tmp_path, "[mission]\nalpha_mn_deg = 2.0\n"))
    with pytest.raises(ValueError, match=r"fly\.toml: shot: Extra inputs"):
        load_fly_config(write(tmp_path, "shot = 40\n"))
    with pytest.raises(ValueError, match=r"unknown mission parameter\(s\) \['alpha_mn'\]"):
        mission_params_from_flat({"alpha_mn": 0.1})


def test_out_of_range_values_are_refused_naming_the_key(tmp_path):
    with pytest.raises(ValueError, match=r"mission\.alpha_min_deg: .*less than or equal to 45"):
        load_fly_config(write(tmp_path, "[mission]\nalpha_min_deg = 60.0\n"))
    with pytest.raises(ValueError, match=r"shots: .*greater than or equal to 4"):
        load_fly_config(write(tmp_path, "shots = 2\n"))
    with pytest.raises(ValueError, match="give one of shots, step_deg and side_overlap"):
        load_fly_config(write(tmp_path, "shots = 40\nstep_deg = 5.0\n"))
    # what the file cannot express is checked by the parameter groups, naming the field
    with pytest.raises(ValueError, match="paper_lead_cap"):
        mission_params_from_flat({"paper_lead_cap": 1.5})
    with pytest.raises(ValueError, match="does not exist"):
        load_fly_config(tmp_path / "missing.toml")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_fly_config(write(tmp_path, "shots = = 4\n"))


def test_flags_override_the_file(tmp_path):
    path = write(
        tmp_path, 'controller = "servo"\nshots = 48\nlevels = 2\n[mission]\ncoast_s = 2.0\n'
    )
    cfg = load_fly_config(path, controller="paper", levels=None, seed=7)
    assert (cfg.controller, cfg.levels, cfg.seed, cfg.shots_per_round) == ("paper", 2, 7, 48)
    # a spacing flag replaces the file's spacing, whichever of the three it gave
    assert load_fly_config(path, step_deg=10.0).shots_per_round == 36
    assert mission_params(load_fly_config(path, step_deg=10.0)).safety.coast_s == 2.0
    # benchmarks/mission.py --set: [mission] keys as flags, as written in a file
    bench = load_fly_config(mission={"shift_yaw": "none", "paper_confirm_deg": 0.0})
    p = mission_params(bench)
    assert p.paper.shift_yaw == "none" and p.paper.paper_confirm == 0.0


def test_the_resolved_config_loads_back_equal(tmp_path):
    path = write(
        tmp_path,
        """
        controller = "paper"
        step_deg = 3.0
        video_size = [800, 600]
        [mission]
        alpha_min_deg = 2.5
        shift_yaw = "arc"
        """,
    )
    cfg = load_fly_config(path)
    out = tmp_path / "run" / "config.toml"
    out.parent.mkdir()
    p = mission_params(cfg, marker_radius_m=0.1, shift_lag_s=0.05)
    write_config(cfg, out, camera="phantom4", mission=flat_mission_fields(p))
    again = load_fly_config(out)
    # the spacing is written as the shots it resolved to; all else as it was, the mission's
    # keys as resolved (every photo-check threshold written out: the same parameters below)
    assert replace(cfg, source=again.source, mission=again.mission) == again
    assert cfg.mission.items() <= again.mission.items()
    assert again.shots_per_round == 120 and again.source["shots"] == 120
    assert mission_params(again, marker_radius_m=0.1, shift_lag_s=0.05) == p
    # the record of what the runner resolved is kept, flat, and is no input
    doc = tomllib.loads(out.read_text(encoding="utf-8"))
    assert doc["resolved"]["camera"] == "phantom4"
    assert doc["resolved"]["mission"]["shift_lag_s"] == 0.05
    assert mission_params_from_flat(doc["resolved"]["mission"]) == p
    # written again from what was loaded: the same document
    out2 = tmp_path / "again.toml"
    write_config(again, out2, camera="phantom4", mission=flat_mission_fields(p))
    assert tomllib.loads(out2.read_text(encoding="utf-8")) == doc


def test_flat_fields_round_trip():
    p = MissionParams(controller="paper", paper=PaperParams(alpha_min=0.05, shift_yaw="none"))
    assert mission_params_from_flat(flat_mission_fields(p)) == p
    # the flat names are the groups' fields, not the groups
    with pytest.raises(ValueError, match=r"unknown mission parameter\(s\) \['paper'\]"):
        mission_params_from_flat({"paper": PaperParams()})
