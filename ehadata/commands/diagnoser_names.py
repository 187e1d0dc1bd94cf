"""The registered diagnosers' names, for the help texts of ``evaluate``, ``roc`` and ``report``.

``ehadata COMMAND --help`` must not import the diagnosers (their modules define compiled
functions and pull in scikit-learn), so the names are listed here; a test keeps them equal to
:data:`ehadata.diagnosers.DIAGNOSERS` and :data:`ehadata.diagnosers.DEFAULT_REPORT`. The
commands themselves use the registry.
"""

#: The names of :data:`ehadata.diagnosers.DIAGNOSERS`, in its order.
DIAGNOSER_NAMES = ("fdtde-stored", "fdtde-replay", "ekf", "ukf", "pca", "iforest", "random-forest", "minirocket",
                   "nuio-replay", "eso-replay", "ndo-replay", "ndo-stored", "loe-stored", "nuio-stored", "stored")
#: :data:`ehadata.diagnosers.DEFAULT_REPORT`.
DEFAULT_REPORT_NAMES = tuple(n for n in DIAGNOSER_NAMES if n not in ("stored", "ukf"))
