"""The ``[photo_checks]`` table of a fly config file: the photo-check thresholds as keys,
validated like the other tables, reaching the mission's PhotoCheckParams."""

from __future__ import annotations

from pathlib import Path

import pytest

from orbitscan.app.config import load_fly_config, mission_params
from orbitscan.cli import main
from orbitscan.core.photo_checks import PhotoCheckParams


def _config(tmp_path: Path, table: str) -> Path:
    path = tmp_path / "fly.toml"
    path.write_text(f"shots = 12\n[photo_checks]\n{table}\n", encoding="utf-8")
    return path


def test_photo_check_keys_reach_the_mission(tmp_path: Path) -> None:
    cfg = load_fly_config(_config(tmp_path, "min_sharpness_ratio = 0.45\nmax_reshoots = 1"))
    photo = mission_params(cfg).photo
    assert photo.min_sharpness_ratio == 0.45 and photo.max_reshoots == 1
    # the keys not given keep the tuned defaults
    assert photo.max_blur_px == PhotoCheckParams().max_blur_px
    # no table: the defaults, and the flat mission fields carry none of its keys
    plain = load_fly_config(shots=12)
    assert mission_params(plain).photo == PhotoCheckParams()
    assert "max_reshoots" not in plain.mission


@pytest.mark.parametrize(
    ("table", "what"),
    [
        ("min_sharpness_ratio = 1.5", "min_sharpness_ratio"),
        ("max_reshoots = -1", "max_reshoots"),
        ("max_blur_px = 0", "max_blur_px"),
        ("dark_level = 200\nbright_level = 100", "dark_level"),
        ("sharpness = 0.5", "sharpness"),
    ],
)
def test_a_bad_photo_check_key_is_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], table: str, what: str
) -> None:
    path = _config(tmp_path, table)
    with pytest.raises(ValueError, match="photo_checks"):
        load_fly_config(path)
    code = main(["fly", "--config", str(path), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("orbitscan: error:")
    assert what in err[0]
