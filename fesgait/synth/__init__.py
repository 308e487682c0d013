"""Synthetic walking trajectories fitted to a real trial.

* :mod:`fesgait.synth.harmonics`: the stride representations (Fourier kinematics, stance sine-series ground
  reaction, stance Legendre centre of pressure), evaluated with numpy;
* :mod:`fesgait.synth.fit`: least-squares fit of those representations to the complete strides of a trial, and
  the canonical JSON of the coefficients (the shipped ``csu_treadmill_fit.json`` comes from the CSU treadmill
  trial);
* :mod:`fesgait.synth.generate`: many strides with stride-to-stride variation, reproducible from a seed, as a
  :class:`fesgait.io.recording.Recording` or a trajectory CSV (``trajectories/treadmill-230.csv``: 230 strides,
  seed 1).
"""
