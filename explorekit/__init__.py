"""explorekit: frontier-based robot exploration with learned termination and saliency (a research framework).

The package is in three parts: ``explorekit.engine`` (grids, maps, sensing, frontiers, planning,
metrics), ``explorekit.nn`` (the termination classifier, its rendering, CAMs and
saliency areas) and ``explorekit.experiments`` (tracking, jobs, reports). The core sits at the top:
the runner and the utility u(f) that meet the plugins there, the plugin protocols and hooks, the config and the CLI.
"""

from explorekit import moved

__version__ = "0.1.0"

moved.install()
