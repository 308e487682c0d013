"""fesgait: FES activation patterns, one channel per muscle, that make a subject's leg track a walking trajectory.

The model and controller follow Popovic et al. (1999), "Optimal control of walking with functional electrical
stimulation: a computer simulation study", with the corrections listed in ``docs/conventions.md``.  The muscles are
the subject's muscle set: the paper's four equivalent muscles, or the six-muscle leg with the biarticular
hamstrings and rectus femoris (``docs/muscles.md``).
"""

__version__ = "0.1.0"
