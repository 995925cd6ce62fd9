"""`--signing-key FILE` of fly, track, mission and sitl: a bad key file is refused in one line, exit 2,
before anything connects or starts; the key reaches the link's parameters."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest
from cli_helpers import refused

from orbitscan.cli.common import MavlinkFlags

URL = "udpin://127.0.0.1:9"  # nothing would answer: the refusal must come before connecting


def test_the_key_reaches_the_links_parameters(tmp_path: Path) -> None:
    key_file = tmp_path / "k"
    key_file.write_text("passphrase:drone\n")
    link = MavlinkFlags(connect=URL, signing_key=str(key_file))
    params = link.params("phantom4")
    assert params.signing_key == hashlib.sha256(b"drone").digest()
    key = params.signing_key
    for text in (repr(params), repr(link)):  # the secret is kept out of logs
        assert str(key) not in text and key.hex() not in text


@pytest.mark.parametrize(
    "verb", [["fly"], ["track"], ["sitl", "--duration", "1"], ["mission", "status"]]
)
@pytest.mark.parametrize(
    ("content", "says"),
    [(None, "cannot be read"), ("abc", "3 hex digits, not 64"), ("", "is empty")],
)
def test_a_bad_key_file_is_refused_before_anything_connects(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, verb: list[str], content: str | None,
    says: str,
) -> None:  # fmt: skip
    key_file = tmp_path / "signing.key"
    if content is not None:
        key_file.write_text(content)
    connect = [] if verb[0] == "sitl" else ["--connect", URL]
    args = [*verb, *connect, "--signing-key", str(key_file)]
    line = refused(capsys, args, "--signing-key ", says, "; accepted: ", "64 hex digits")
    assert "passphrase:TEXT" in line


def test_a_signing_key_needs_connect(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    refused(capsys, ["fly", "--signing-key", str(tmp_path / "k")], "--signing-key", "--connect")
