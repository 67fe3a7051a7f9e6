"""The ``cnn`` termination criterion: the learned classifier says when the map is explored (paper §III-B).

``check`` is True when P(explored) ≥ ``threshold``. In ``record`` mode (the paper) the runner only
records T̄, the first time this happens, and explores on until no frontier is left; in ``stop``
mode it ends the run there. The criterion never runs the network twice on one map: when the
decision's saliency map carries P(explored) for the same grid from the same weights (a
``ClassifierSaliencyMap`` from the ``gradcam``/``gradcam_pp``/``random`` providers), that value is
used; otherwise the shared cached classifier of the checkpoint runs forward once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from explorekit.nn.recompute import RecomputeGate
from explorekit.nn.render import grid_digest
from explorekit.protocols import DecisionState
from explorekit.validation import check_choice, check_range

if TYPE_CHECKING:
    from explorekit.nn.model import Classifier

MODES = ("record", "stop")


class CnnTermination:
    """Explored when the termination classifier's P(explored) reaches ``threshold``."""

    name: ClassVar[str] = "cnn"

    @dataclass
    class Config:
        """``checkpoint``: the classifier file (``None`` → ``explorekit.nn.model.DEFAULT_CHECKPOINT``).
        ``threshold``: P(explored) at or above which the map is explored. ``mode``: ``record`` or
        ``stop``. ``every_k``: run on the first and every k-th call; other calls repeat the last verdict.
        ``recompute_fraction``: run only when more than this share of the known cells changed since the
        last run (0, the paper: every call). Set both with ``classifier.recompute_fraction`` so that the
        saliency provider skips the same decisions and its pass keeps serving this criterion. The last
        map of a run (no frontier left) is always read, so T̄ is never missed by skipping.
        """

        checkpoint: str | None = None
        threshold: float = 0.5
        mode: str = "record"
        every_k: int = 1
        recompute_fraction: float = 0.0

        def __post_init__(self) -> None:
            check_range("termination.cnn.threshold", self.threshold, low=0.0, high=1.0)
            check_choice("termination.cnn.mode", self.mode, MODES)
            RecomputeGate("termination.cnn", self.every_k, self.recompute_fraction)

    def __init__(self, config: CnnTermination.Config) -> None:
        from explorekit.nn.model import get_classifier

        self.config = config
        self.classifier: Classifier = get_classifier(config.checkpoint)
        self.last_score: float | None = None  # P(explored) of the last map evaluated (protocols.ScoringCriterion)
        self.last_source: str | None = None
        self.first_explored_time_s: float | None = None
        self.first_explored_decision: int | None = None
        self.gate = RecomputeGate("termination.cnn", config.every_k, config.recompute_fraction)
        self._verdict = False

    def check(self, state: DecisionState) -> bool:
        """True when the map of ``state`` is explored; read when the gate finds it due, and on the last map."""
        if not self.gate.due(state.known) and state.frontiers:
            return self._verdict
        self.gate.mark(state.known)
        self.last_score, self.last_source = self._probability(state)
        self._verdict = self.last_score >= self.config.threshold
        if self._verdict and self.first_explored_time_s is None:
            self.first_explored_time_s, self.first_explored_decision = state.time_s, state.decision
        return self._verdict

    def _probability(self, state: DecisionState) -> tuple[float, str]:
        """P(explored) and where it came from: ``saliency`` (shared) or ``network`` (own forward)."""
        from explorekit.nn.cam import ClassifierSaliencyMap

        digest = grid_digest(state.known)
        saliency = state.saliency
        if (
            isinstance(saliency, ClassifierSaliencyMap)
            and saliency.p_explored is not None
            and saliency.weights_sha256 == self.classifier.weights_sha256
            and saliency.grid_digest == digest
            and saliency.transform.size == (self.classifier.input_size, self.classifier.input_size)
        ):
            return saliency.p_explored, "saliency"
        return self.classifier.p_explored(self.classifier.render(state.known).image), "network"
