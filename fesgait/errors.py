"""Errors that the command line turns into exit codes, and the exit codes themselves."""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """Exit status of every fesgait command."""

    OK = 0
    INTERNAL_ERROR = 1
    BAD_INPUT = 2
    PARTIAL_FAILURE = 3
    INTERRUPTED = 130


class InputError(Exception):
    """Bad input: a file, a field or a setting that cannot be used as it is.

    Carries every problem found, one line each, so that a user can fix them all in one go.

    Parameters
    ----------
    source
        The file (or option) the problems are in; empty when each problem already names its file.
    problems
        One human-readable line per problem: which field or row, what was found, what was expected.
    """

    def __init__(self, source: str, problems: list[str]):
        self.source = source
        self.problems = list(problems)
        super().__init__(self.format())

    def format(self) -> str:
        if not self.source:
            return "\n".join(self.problems)
        return "\n".join(f"{self.source}: {p}" for p in self.problems)
