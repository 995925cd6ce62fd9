"""Fuzz every verb: hostile values for every option and damaged copies of every file kind, each
run in-process within 10 s and 1 GiB; exit 0 with a valid result or exit 2 with one error line.

The command lines come from the click commands themselves (fuzz_verbs.py), so a new option is
fuzzed as soon as it exists; a new verb fails test_every_verb_is_fuzzed until it is listed.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest
from fuzz_helpers import check_outcome, fuzz_profile_name, run_cli
from fuzz_inputs import FileMaker, FileSpec
from fuzz_verbs import (
    BASELINES,
    VERBS,
    WARM_UPS,
    Drawn,
    Verb,
    all_verb_paths,
    argv_tokens,
    click_command,
    option_key,
)
from hypothesis import given, settings

WARM_UP_TIME_S = 300.0  # the first run of a verb compiles numba kernels and starts OpenGL

# Verbs another change is making safe right now, with the reason: their breaches are listed
# (xfail, not strict), not hidden. Empty: every verb keeps the promise.
IN_PROGRESS: dict[str, str] = {}


@contextlib.contextmanager
def _cwd(folder: Path) -> Iterator[None]:
    old = Path.cwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(old)


def _run_example(
    verb: Verb,
    drawn: Drawn,
    root: Path,
    samples: tuple[dict[str, bytes], Path],
    *,
    time_s: float | None = None,
) -> None:
    folder = Path(tempfile.mkdtemp(dir=root))
    try:
        maker = FileMaker(folder, *samples)
        argv = [t if isinstance(t, str) else maker.make(t) for t in drawn.tokens]
        with _cwd(folder):
            outcome = run_cli(argv) if time_s is None else run_cli(argv, time_s=time_s)
        check_outcome(
            outcome,
            exit_1_ok=verb.exit_1_ok,
            error_lines=verb.error_lines,
            non_finite=(*drawn.non_finite, *maker.non_finite),
        )
        if time_s is not None:  # the baseline must succeed, not merely fail cleanly
            expected = (verb.baseline_rc, 1) if verb.exit_1_ok else (verb.baseline_rc,)
            assert outcome.rc in expected, outcome
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _params() -> list[object]:
    out = []
    for v in VERBS:
        marks = (
            [pytest.mark.xfail(reason=IN_PROGRESS[v.name], strict=False)]
            if v.name in IN_PROGRESS
            else []
        )
        out.append(pytest.param(v, id=v.name.replace(" ", "-"), marks=marks))
    return out


@pytest.mark.timeout(1800)
@pytest.mark.parametrize("verb", _params())
@pytest.mark.usefixtures("no_flight_no_server")
def test_fuzz_verb(
    verb: Verb, fuzz_root: Path, fuzz_samples: tuple[dict[str, bytes], Path]
) -> None:
    for line in (BASELINES[verb.name], *WARM_UPS.get(verb.name, ())):
        _run_example(
            verb, Drawn((*verb.path, *line)), fuzz_root, fuzz_samples, time_s=WARM_UP_TIME_S
        )
    profile = settings.get_profile(fuzz_profile_name())

    @settings(profile, max_examples=max(4, round(profile.max_examples * verb.weight)))
    @given(argv_tokens(verb))
    def fuzz(drawn: Drawn) -> None:
        _run_example(verb, drawn, fuzz_root, fuzz_samples)

    fuzz()


def test_every_verb_is_fuzzed() -> None:
    assert {v.path for v in VERBS} == all_verb_paths()
    assert set(BASELINES) == {v.name for v in VERBS}


@pytest.mark.parametrize("verb", VERBS, ids=lambda v: v.name.replace(" ", "-"))
def test_fuzz_spec_names_real_options(verb: Verb) -> None:
    """A renamed option must not silently drop out of the valid pools."""
    keys = {option_key(p) for p in click_command(verb.path).params}
    groups = [*verb.one_of, *verb.at_most_one, *verb.requires.values(), verb.requires]
    named = set(verb.valid) | set(verb.files) | set(verb.hostile) | set(verb.always)
    named |= set(verb.numeric).union(*map(set, groups))
    assert named <= keys, named - keys
    for token in BASELINES[verb.name]:
        assert isinstance(token, FileSpec) or not token.startswith("--") or token in keys
