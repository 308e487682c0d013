"""fesgait: four-channel FES activation patterns that make a subject's leg track a walking trajectory.

The model and controller follow Popovic et al. (1999), "Optimal control of walking with functional electrical
stimulation: a computer simulation study", with the corrections listed in ``docs/conventions.md``.
"""

__version__ = "0.1.0"
