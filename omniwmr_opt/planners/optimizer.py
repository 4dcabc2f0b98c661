"""Direct-collocation optimizer: split the seam between arm and platform, choose the mount offset, and
minimize the torque peaks (CasADi + IPOPT, exact derivatives).

The façade of the optimizer (single seams and weld jobs alike), at the top of ``planners``: the NLP is :mod:`.nlp`, solving,
verifying and diagnosing it from one start :mod:`.solving`, the starts :mod:`.starts`, the multi-start
and :func:`optimize` :mod:`.multistart`. Modules inside ``planners`` import those, never this one.
"""

from __future__ import annotations

from .multistart import optimize
from .multistart import optimize_from, seams_first_start
from .nlp import LIMIT_MARGIN, PEAK_SPREAD, CollocationNLP, build_nlp, smoothness_weight, torque_objective
from .phases import keepout_edges, node_times
from .solving import (SUCCESS, Solution, diagnose, initial_guess, resample, sampled_motion, seam_start, solve_nlp,
                      start_peaks, verify, weighted_share)

__all__ = ["LIMIT_MARGIN", "PEAK_SPREAD", "SUCCESS", "CollocationNLP", "Solution", "build_nlp", "diagnose", "initial_guess",
           "keepout_edges", "node_times", "optimize", "optimize_from", "resample", "sampled_motion", "seam_start",
           "seams_first_start", "smoothness_weight", "solve_nlp", "start_peaks", "torque_objective", "verify",
           "weighted_share"]
