"""The `orbitscan` command line: one verb per user task, each with --help and most with --json."""

from __future__ import annotations

import importlib
import logging
import sys
from collections.abc import Sequence

import typer
from typer._click import exceptions as click_exc  # typer vendors click

from orbitscan.cli.common import err_console
from orbitscan.cli.errors import (
    EXIT_INTERNAL,
    EXIT_USER,
    describe_user_error,
    one_line,
    save_traceback,
)

app = typer.Typer(
    name="orbitscan",
    help="Fly a camera drone around a large object guided by ground markers, plan aerial "
    "photography, and check the 3D reconstruction. Runs on the built-in simulator by default.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# Each module adds its verbs to `app` in a `register(app)` function.
_MODULES = [
    "cameras",
    "plan",
    "detect",
    "sim",
    "fly",
    "reconstruct",
    "avoid",
    "track",
    "pose",
    "dashboard",
    "sitl",
    "mission",
    "campaign",
]


def _register_all() -> None:
    for name in _MODULES:
        try:
            module = importlib.import_module(f"orbitscan.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"orbitscan.cli.{name}":
                continue
            raise
        module.register(app)


@app.callback()
def _root() -> None:
    """Fly, plan, detect, reconstruct. `orbitscan VERB --help` explains each verb."""


_register_all()


def _print_line(text: str) -> None:
    err_console.print(one_line(text), markup=False, highlight=False, soft_wrap=True)


def _usage_error(exc: click_exc.ClickException) -> str:
    """A click usage error (bad option, bad value, missing argument) as one line."""
    message = exc.format_message().rstrip(".")
    ctx = getattr(exc, "ctx", None)
    hint = f"; see '{ctx.command_path} --help'" if ctx is not None else ""
    return f"orbitscan: error: {message}{hint}"


def _report(exc: Exception, args: Sequence[str]) -> int:
    """One line for ``exc``: a user error (exit 2) or a bug with its traceback saved (exit 1)."""
    message = describe_user_error(exc)
    if message is not None:
        _print_line(f"orbitscan: error: {message}")
        return EXIT_USER
    try:
        saved = f"traceback saved to {save_traceback(exc, args)}"
    except OSError as save_exc:
        saved = f"the traceback could not be saved: {save_exc}"
    _print_line(f"orbitscan: internal error: {type(exc).__name__}: {exc} ({saved})")
    return EXIT_INTERNAL


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; user errors become one line on stderr and exit code 2, bugs exit code 1.

    Never prints a traceback: an unexpected exception prints one line with the path of the
    file its traceback was saved to (see ``orbitscan.cli.errors``).
    """
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        command = typer.main.get_command(app)
        rc = command.main(args=args, prog_name="orbitscan", standalone_mode=False)
    except typer.Exit as exc:
        rc = int(exc.exit_code or 0)
    except typer.Abort:
        err_console.print("orbitscan: aborted")
        return 130
    except KeyboardInterrupt:
        rc = 130
    except SystemExit as exc:  # typer exits on a broken stdout pipe
        return exc.code if isinstance(exc.code, int) else EXIT_INTERNAL
    except click_exc.NoArgsIsHelpError as exc:
        exc.show()
        return 0
    except click_exc.ClickException as exc:
        _print_line(_usage_error(exc))
        return EXIT_USER
    except Exception as exc:
        return _report(exc, args)
    if rc == 130:  # typer turns Ctrl-C into Exit(130)
        err_console.print("orbitscan: interrupted", highlight=False)
    return rc if isinstance(rc, int) else 0
