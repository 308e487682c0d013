"""The provenance every report and pattern file carries: what made it, with which options, from which result.

The result file's own root attributes (its fesgait version, settings, subject and input hashes) are carried along
whole, JSON-valued ones parsed, next to the result file's SHA-256.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from typing import Any

from fesgait import __version__
from fesgait.io.result_reader import ResultFile


def _parsed(value: str) -> Any:
    if value[:1] in ("{", "["):
        try:
            return json.loads(value)
        except json.JSONDecodeError:
            return value
    return value


def output_provenance(result: ResultFile, command: str, options: dict[str, Any],
                      other_inputs: dict[str, str] | None = None) -> dict[str, Any]:
    """Provenance of an output made by ``command`` from ``result``.

    Parameters
    ----------
    result
        The result file read.
    command
        ``"report"`` or ``"patterns"``.
    options
        The options that shaped the output (threshold, rate, ...), JSON-serialisable.
    other_inputs
        Further input files and their SHA-256 (for example a subject file with recruitment curves).
    """
    return {
        "fesgait_version": __version__,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": command,
        "options": options,
        "result_file": str(result.path),
        "result_sha256": result.sha256,
        "result_format": result.attrs.get("format", ""),
        "result_provenance": {k: _parsed(v) for k, v in sorted(result.attrs.items())},
        "other_inputs": dict(other_inputs or {}),
    }


def provenance_line(provenance: dict[str, Any]) -> str:
    """A one-line human summary: version, command, result file and its hash."""
    p = provenance
    return (f"fesgait {p['fesgait_version']} {p['command']} of {p['result_file']} (sha256 {p['result_sha256']}), "
            f"{p['created_utc']}")
