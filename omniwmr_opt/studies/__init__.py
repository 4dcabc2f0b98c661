"""Studies: the paper's reproduction (:mod:`.paper`) and the design studies run by the study engine
(:mod:`.engine`). Importing the package registers the built-in study kinds (``mount`` and ``pareto`` in
:mod:`.design`, ``speed`` in :mod:`.speed`), so a worker process that unpickles a task knows its kind."""

from . import design, speed  # noqa: F401 (registers the study kinds)
