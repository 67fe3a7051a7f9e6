"""Built-in exploration strategies: NF, IG and IG* (paper §III-A), and ``policy``, a saved learned policy;
the core adds the β·S(f) term to each."""

from __future__ import annotations

from explorekit.hookspecs import hookimpl
from explorekit_strategies.information_gain import InformationGain, NearestFrontier, OracleInformationGain
from explorekit_strategies.policy import LearnedPolicy


@hookimpl
def explorekit_register_strategies() -> list[type]:
    return [NearestFrontier, InformationGain, OracleInformationGain, LearnedPolicy]
