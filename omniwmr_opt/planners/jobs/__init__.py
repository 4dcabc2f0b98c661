"""Planners for weld jobs of several seams: the baseline with ruckig transits (:mod:`.baseline`), the
multi-phase collocation NLP (:mod:`.nlp`) and its solve, start and verification (:mod:`.optimizer`)."""

from .baseline import job_baseline, job_with_transits
from .optimizer import JobSolution, optimize_job, resample_job, seams_first_start, solve_job_nlp, verify_job

__all__ = ["JobSolution", "job_baseline", "job_with_transits", "optimize_job", "resample_job", "seams_first_start",
           "solve_job_nlp", "verify_job"]
