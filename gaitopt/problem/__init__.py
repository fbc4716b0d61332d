"""The formulation: a gait as a nonlinear program, for any robot (a model is data).

- :mod:`~gaitopt.problem.transcription` — collocation schemes (trapezoidal, Hermite–Simpson,
  Legendre–Gauss–Radau) as small classes over one base;
- :mod:`~gaitopt.problem.formulation` — :class:`GaitProblem`: the swing phase, contact, impact,
  relabelling and periodicity, built once with parameters and re-solved;
- :mod:`~gaitopt.problem.costs` — the study's costs and user terms (point functions);
- :mod:`~gaitopt.problem.guess` — initial guesses and warm starts.
"""

from gaitopt._compat import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "GaitProblem": "formulation",
        "BuiltProblem": "formulation",
        "DEFAULT_INTERVALS": "formulation",
    },
    fallback=("formulation",),  # gaitopt.problem was the module formulation is now
)
