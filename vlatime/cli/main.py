"""Entry point of the `vlatime` command.

Each command lives in its own module and is one call into the library. This
module imports them (which registers them on the app) and turns every
`VlatimeError`, and click's own usage errors, into one line and exit code 2.
"""

from __future__ import annotations

import os
import sys

# vlatime uses no pydantic plugin, and looking for one reads the entry points of
# every installed package: milliseconds of simulate's first call beside torch and
# transformers (benchmarks/results/design_notes.json, `pydantic_plugin_scan`).
# A user who sets the variable (to load a plugin by name, say) keeps their value.
os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")

import typer  # noqa: E402

from vlatime.cli import fleet, plot, profile, report, serve, simulate, sweep, validate, whatif  # noqa: F401,E402  (registers the commands)
from vlatime.cli.app import app  # noqa: E402
from vlatime.errors import Terminated, VlatimeError  # noqa: E402


def _click_exceptions():
    """The click exception classes this typer raises: recent typers vendor click
    as `typer._click`, older ones use click itself."""
    try:
        from typer._click import exceptions as exc  # type: ignore[attr-defined]
    except ImportError:  # pragma: no cover - older typer
        from click import exceptions as exc
    return exc


def main() -> None:
    exc = _click_exceptions()
    try:
        # without standalone mode typer returns the code of an Exit (Ctrl-C in a command is Exit(130))
        code = app(prog_name="vlatime", standalone_mode=False)
    except VlatimeError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(e.exit_code)
    except exc.NoArgsIsHelpError as e:
        # bare `vlatime` (or `vlatime plot`): the help, on stdout as --help prints it
        print(e.format_message())
        sys.exit(2)
    except exc.UsageError as e:
        # e.g. a bad option value: one line naming the option, like any bad input
        msg = e.format_message().strip().splitlines()
        if msg:  # empty when bare `vlatime` has already printed the help
            print(f"error: {msg[0]}", file=sys.stderr)
        sys.exit(2)
    except exc.ClickException as e:
        print(f"error: {e.format_message()}", file=sys.stderr)
        sys.exit(e.exit_code or 2)
    except typer.Exit as e:
        sys.exit(e.exit_code)
    except typer.Abort:
        print("error: aborted", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        sys.exit(130)
    if isinstance(code, int) and code:
        if code == 130:
            print("error: interrupted", file=sys.stderr)
        elif code == Terminated.exit_code:
            print("error: terminated", file=sys.stderr)
        sys.exit(code)
