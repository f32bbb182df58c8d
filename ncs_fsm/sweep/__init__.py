"""Parameter sweeps: E[J] and the other statistics of a diagram over a grid of parameters, at
given gains or tuned at every point (:class:`TuneSettings`), from options or a study file
(:func:`load_study`)."""

from .grid import MAX_AXIS_VALUES, MAX_POINTS, Axis, grid_points, parse_axis
from .run import MAX_SWEEP_REALISATIONS, SweepResult, sweep
from .study import Study, load_study
from .tune_point import TuneSettings

__all__ = ["MAX_AXIS_VALUES", "MAX_POINTS", "MAX_SWEEP_REALISATIONS", "Axis", "Study",
           "SweepResult", "TuneSettings", "grid_points", "load_study", "parse_axis", "sweep"]
