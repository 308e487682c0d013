"""Turning pydantic validation errors into one line per problem."""

from __future__ import annotations

from pydantic import ValidationError


def format_validation_errors(exc: ValidationError) -> list[str]:
    """One line per pydantic problem: dotted field path, what is wrong, what was found."""
    lines = []
    for err in exc.errors():
        path = ".".join(str(p) for p in err["loc"]) or "(top level)"
        kind = err["type"]
        if kind == "extra_forbidden":
            msg = "unknown key (not part of the format; check the spelling)"
        elif kind == "missing":
            msg = "required key is missing"
        else:
            msg = err["msg"].removeprefix("Value error, ")
            if "input" in err and not isinstance(err["input"], dict):
                msg += f" (got {err['input']!r})"
        lines.append(f"{path}: {msg}")
    return lines
