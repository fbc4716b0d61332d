"""Results: what a solve gives, and how good it is.

- :mod:`~gaitopt.results.gait` — :class:`Gait` and :class:`GaitSpec`, and the gait file format;
- :mod:`~gaitopt.results.stride` — :class:`Stride`, two steps of a turning gait;
- :mod:`~gaitopt.results.verify` — verification independent of the transcription (forward
  simulation, impact map, path constraints between the points);
- :mod:`~gaitopt.results.metrics` — movement metrics (speed, cost of transport, clearance, ...);
- :mod:`~gaitopt.results.export` — trajectories as CSV, MATLAB ``.mat`` or JSON.
"""

from gaitopt._compat import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "Gait": "gait",
        "GaitSpec": "gait",
        "Stride": "stride",
        "verify_gait": "verify",
        "Tolerance": "verify",
        "gait_metrics": "metrics",
    },
)
