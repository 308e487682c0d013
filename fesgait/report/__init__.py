"""What a result file means for a clinician: stimulation timing, stimulator tables, soft states, figures, HTML.

Numerics (arrays in, arrays out): :mod:`~fesgait.report.cycle` (gait-cycle normalisation),
:mod:`~fesgait.report.onsets` (onset and offset of activity), :mod:`~fesgait.report.timing` (onsets over strides),
:mod:`~fesgait.report.phases` (soft-state phases), :mod:`~fesgait.report.stimulator` (frames and pulse widths),
:mod:`~fesgait.report.emg` (EMG comparison), :mod:`~fesgait.report.patterns` (one pattern set per run).
Output: :mod:`~fesgait.report.export` (JSON and CSV, schema ``patterns.schema.json``),
:mod:`~fesgait.report.figures` and :mod:`~fesgait.report.figures_cycle` (matplotlib, Agg canvas),
:mod:`~fesgait.report.html` (the page's HTML), :mod:`~fesgait.report.pages` (what goes on the page, writing it),
:mod:`~fesgait.report.provenance` (what every output carries).  Described in ``docs/report.md``.
"""
