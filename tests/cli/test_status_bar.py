"""cli/common.py's status_bar: the bar of the flying verbs, shown from the first update only."""

from __future__ import annotations

import pytest

from orbitscan.cli.common import status_bar


def test_no_update_no_bar(capsys: pytest.CaptureFixture[str]):
    with status_bar("fly", transient=False):
        pass  # a flight refused on the ground: its error line alone
    assert capsys.readouterr().err.strip() == ""  # no bar (rich ends a live display with a newline)


def test_the_bar_shows_the_last_status(capsys: pytest.CaptureFixture[str]):
    with status_bar("track", transient=False) as show:
        show("first", completed=0, total=2)
        show("round 2.00/2  images 8", completed=2)
    err = capsys.readouterr().err
    assert "track" in err and "round 2.00/2  images 8" in err and "first" not in err
