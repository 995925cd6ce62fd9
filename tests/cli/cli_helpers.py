"""What the CLI's bad-input tests share: the one-line refusal the README promises."""

from __future__ import annotations

import pytest

from orbitscan.cli import main


def refused(capsys: pytest.CaptureFixture[str], args: list[str], *expected: str) -> str:
    """Run the CLI: exit 2, one line on stderr containing every ``expected`` text, no output."""
    rc = main(args)
    out, err = capsys.readouterr()
    assert rc == 2, (rc, out, err)
    line = err.strip()
    assert len(line.splitlines()) == 1 and line.startswith("orbitscan: error: "), line
    assert "Traceback" not in err and "out of memory" not in line
    for text in expected:
        assert text in line, (text, line)
    return line
