"""What every command shares: consoles, and the mapping from errors to exit codes."""

from __future__ import annotations

import functools
import sys
import traceback
from collections.abc import Callable
from typing import Any, TypeVar

import typer
from rich.console import Console
from rich.text import Text

from fesgait.errors import ExitCode, InputError

F = TypeVar("F", bound=Callable[..., Any])

#: Width used when output goes to a file or pipe (rich would otherwise wrap tables at 80 columns).
PIPE_WIDTH_COLUMNS = 140

console = Console(highlight=False, width=None if sys.stdout.isatty() else PIPE_WIDTH_COLUMNS)
err_console = Console(stderr=True, highlight=False, width=None if sys.stderr.isatty() else PIPE_WIDTH_COLUMNS)


def report_input_error(exc: InputError) -> None:
    """Print one line per problem on stderr."""
    for line in exc.format().splitlines():
        err_console.print(Text.assemble(("error:", "bold red"), " ", line), soft_wrap=True)


def handle_errors(func: F) -> F:
    """Run a command; bad input exits 2, an interrupt exits 130, anything unexpected exits 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except InputError as exc:
            report_input_error(exc)
            raise typer.Exit(ExitCode.BAD_INPUT) from None
        except typer.Exit:
            raise
        except KeyboardInterrupt:
            err_console.print("interrupted; outputs are written whole or not at all")
            raise typer.Exit(ExitCode.INTERRUPTED) from None
        except Exception as exc:  # the last line of defence: report, never a bare traceback
            err_console.print(Text.assemble(("internal error:", "bold red"), f" {type(exc).__name__}: {exc}"),
                              soft_wrap=True)
            err_console.print(traceback.format_exc(), markup=False, soft_wrap=True)
            raise typer.Exit(ExitCode.INTERNAL_ERROR) from None

    return wrapper  # type: ignore[return-value]
