"""The ``fesgait`` command: a thin typer app; each command lives in its own module."""

from __future__ import annotations

import gc
import os

import typer

from fesgait import __version__
from fesgait.cli.common import use_shell_conventions
from fesgait.cli.lazy import LazyCommand, LazyGroup


class _Commands(LazyGroup):
    """The commands, in the order ``--help`` lists them; each module is imported when its command is looked up."""

    lazy_commands = (
        LazyCommand("simulate", "fesgait.cli.simulate", "simulate"),
        LazyCommand("validate", "fesgait.cli.validate", "validate"),
        LazyCommand("generate", "fesgait.cli.generate", "generate"),
        LazyCommand("example", "fesgait.cli.example", "example"),
        LazyCommand("import", "fesgait.cli.import_cmd", "import_trajectory"),
        LazyCommand("batch", "fesgait.cli.batch", "batch"),
        LazyCommand("report", "fesgait.cli.report", "report"),
        LazyCommand("patterns", "fesgait.cli.patterns", "patterns"),
        LazyCommand("replay", "fesgait.cli.replay", "replay"),
        LazyCommand("controller", "fesgait.cli.controller", "controller"),
        LazyCommand("export", "fesgait.cli.export", "export"),
        LazyCommand("stimulate", "fesgait.cli.stimulate", "stimulate"),
        LazyCommand("sensitivity", "fesgait.cli.sensitivity", "sensitivity", cls="SensitivityCommand"),
        LazyCommand("scale", "fesgait.cli.scale", "scale"),
        LazyCommand("subject", "fesgait.cli.subject", "subject_app"),
    )


app = typer.Typer(
    name="fesgait",
    cls=_Commands,
    help="Subject-specific FES activation patterns for walking, one channel per muscle of the subject's set "
         "(Popovic et al. 1999 model).",
    no_args_is_help=True,
    add_completion=True,  # --install-completion / --show-completion for bash, zsh, fish and PowerShell
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts hold units in brackets ("[s]"), which are not markup
)
use_shell_conventions(app)  # commands registered with app.command() (the lazy ones get it when built)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"fesgait {__version__}")
        raise typer.Exit()


@app.callback()
def _root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")) -> None:
    """fesgait: the activation of each muscle of a subject's set (the paper's four equivalent muscles, or six) that
    makes the leg track a walking trajectory."""


def main() -> None:
    """Console-script entry point.

    When the command has finished, every object still alive is moved out of the garbage collector's reach
    (``gc.freeze``): otherwise Python, as it exits, searches all of them (numpy's, typer's, pydantic's schemas) for
    reference cycles to free, which takes many times longer than reading and checking a subject file
    (``python benchmarks/bench_startup.py --stages`` times the exit both ways).  The memory goes back to the
    system with the process; ``atexit`` handlers (worker pools, open HDF5 files) still run, and outputs are closed
    before a command returns.

    pydantic's plugins (packages that observe every validation) are not looked for, unless the environment sets
    ``PYDANTIC_DISABLE_PLUGINS`` itself (to an empty value to have them): the search reads the metadata of every
    installed distribution (about 3 ms with the 69 of the development environment, more in a larger one) and no
    plugin has a part in checking fesgait's files.
    """
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
    try:
        app()
    finally:
        gc.freeze()
