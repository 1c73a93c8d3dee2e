"""Entry point of the `vlatime` command.

Each command lives in its own module and is one call into the library. This
module only builds the typer app and turns `VlatimeError` into a one-line
message with exit code 2.
"""

from __future__ import annotations

import sys

import typer

from vlatime.errors import VlatimeError

app = typer.Typer(
    name="vlatime",
    help="Predict how fast (T_action) and how fluently (T_halt) a VLA policy runs under each execution pipeline.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# Command modules register themselves on `app` when imported.
from . import simulate_cmd  # noqa: E402,F401
from . import profile_cmd  # noqa: E402,F401
from . import report_cmd  # noqa: E402,F401


def main() -> None:
    try:
        app(standalone_mode=False)
    except VlatimeError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except typer.Exit as e:
        sys.exit(e.exit_code)
    except typer.Abort:
        print("error: aborted", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        sys.exit(130)
    except Exception as e:  # click usage errors arrive here in standalone_mode=False
        import click

        if isinstance(e, click.exceptions.UsageError):
            msg = e.format_message().splitlines()[0] if e.format_message() else str(e)
            print(f"error: {msg}", file=sys.stderr)
            sys.exit(2)
        if isinstance(e, click.exceptions.ClickException):
            print(f"error: {e.format_message()}", file=sys.stderr)
            sys.exit(e.exit_code or 2)
        raise
