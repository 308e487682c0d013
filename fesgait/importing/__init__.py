"""Import stage of ``fesgait import``: from a lab's recording to the trajectory CSV.

The readers (``fesgait/io/c3d.py``, ``opensim.py``, ``marker_table.py``) turn a file into a
:class:`~fesgait.io.recording.Recording` in the fesgait conventions; the small modules here are the steps they
share: lab axes, sagittal projection, gait events from markers, force plates, the force of one foot, resampling,
plausibility checks and the CSV header.  ``docs/import.md`` describes each step.
"""
