"""What every importer returns: the recording in the fesgait conventions, and what was done to get it."""

from __future__ import annotations

from dataclasses import dataclass, field

from fesgait.io.recording import Recording


@dataclass
class ImportResult:
    """An imported trial.

    Attributes
    ----------
    recording
        Angles [rad], forces [N], positions [m] in the fesgait conventions (seen from the subject's right).
    format
        ``c3d``, ``opensim`` or ``markers``.
    side
        The leg imported, ``right`` or ``left``.
    axes
        Which lab axes became the walking direction (X) and the vertical (Y), and how they were found.
    notes
        One line per thing done to the data (units, gaps, resampling, strides left without a force record).
    event_sources
        Where each heel strike of the recording came from, in order (``force plate 2``, ``markers +22 ms
        (calibrated)``, ...); empty when the format's events all come from one force signal.
    """

    recording: Recording
    format: str
    side: str
    axes: str
    notes: list[str] = field(default_factory=list)
    event_sources: list[str] = field(default_factory=list)
