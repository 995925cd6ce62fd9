"""`orbitscan plan ...`: flight heights, shooting angles, orbits and surveys from a target GSD.

One verb per module (:mod:`.height`, :mod:`.angle`, :mod:`.orbit`, :mod:`.survey`); what they
share is in :mod:`.common`.
"""

from __future__ import annotations

import typer

from orbitscan.cli.plan.angle import angle
from orbitscan.cli.plan.height import height
from orbitscan.cli.plan.markers import markers
from orbitscan.cli.plan.orbit import orbit
from orbitscan.cli.plan.survey import survey

plan_app = typer.Typer(
    help="Plan photography: heights and angles for a GSD, orbits around objects, area surveys.",
    no_args_is_help=True,
)
plan_app.command("height")(height)
plan_app.command("angle")(angle)
plan_app.command("orbit")(orbit)
plan_app.command("survey")(survey)
plan_app.command("markers")(markers)


def register(app: typer.Typer) -> None:
    app.add_typer(plan_app, name="plan")
