"""Built-in exploration strategies: NF, IG and IG* (paper §III-A), each with the β·S(f) term."""

from __future__ import annotations

from explorekit.hookspecs import hookimpl
from explorekit_strategies.frontier_utility import InformationGain, NearestFrontier, OracleInformationGain


@hookimpl
def explorekit_register_strategies() -> list[type]:
    return [NearestFrontier, InformationGain, OracleInformationGain]
