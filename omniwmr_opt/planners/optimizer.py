"""Direct-collocation optimizer: split the seam between arm and platform, choose the mount offset, and
minimize the torque peaks (CasADi + IPOPT, exact derivatives).

The façade of the single-seam optimizer, at the top of ``planners``: the NLP is :mod:`.nlp`, solving,
verifying and diagnosing it from one start :mod:`.solving`, the starts :mod:`.starts`, the multi-start
and :func:`optimize` :mod:`.multistart`. Modules inside ``planners`` import those, never this one.
"""

from __future__ import annotations

from .multistart import optimize
from .nlp import (LIMIT_MARGIN, PEAK_SPREAD, CollocationNLP, build_nlp, keepout_side, node_times, smoothness_weight,
                  torque_objective)
from .solving import (SUCCESS, Solution, diagnose, initial_guess, resample, sampled_motion, seam_start, solve_nlp,
                      start_peaks, verify, weighted_share)

__all__ = ["LIMIT_MARGIN", "PEAK_SPREAD", "SUCCESS", "CollocationNLP", "Solution", "build_nlp", "diagnose", "initial_guess",
           "keepout_side", "node_times", "optimize", "resample", "sampled_motion", "seam_start", "smoothness_weight",
           "solve_nlp", "start_peaks", "torque_objective", "verify", "weighted_share"]
