"""The ``cnn`` termination criterion: the learned classifier says when the map is explored (paper §III-B).

``check`` is True when P(explored) ≥ ``threshold``. In ``record`` mode (the paper) the runner only
records T̄, the first time this happens, and explores on until no frontier is left; in ``stop``
mode it ends the run there. The criterion never runs the network twice on one map: when the
decision's saliency map carries P(explored) for the same grid from the same weights (a
``ClassifierSaliencyMap`` from the ``gradcam``/``gradcam_pp``/``random`` providers), that value is
used; otherwise the shared cached classifier of the checkpoint runs forward once, through the same
frozen copy as the Grad-CAM fast path (``explorekit.nn.cam.frozen_p_explored``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from explorekit.nn.recompute import RecomputeGate, check_pacing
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
        ``every_s``: read again once this many simulated seconds have passed since the last reading,
        however little the map changed, so that skipping delays T̄ by at most that long (``None``: no
        such bound). Such a reading runs the network itself when the saliency map was not recomputed.
        """

        checkpoint: str | None = None
        threshold: float = 0.5
        mode: str = "record"
        every_k: int = 1
        recompute_fraction: float = 0.0
        every_s: float | None = None

        def __post_init__(self) -> None:
            check_range("termination.cnn.threshold", self.threshold, low=0.0, high=1.0)
            check_choice("termination.cnn.mode", self.mode, MODES)
            check_pacing("termination.cnn", self.every_k, self.recompute_fraction)
            if self.every_s is not None:
                check_range("termination.cnn.every_s", self.every_s, low=0.0)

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
        self._last_read_s: float | None = None
        self._seen_saliency: object | None = None

    def check(self, state: DecisionState) -> bool:
        """True when the map of ``state`` is explored.

        The map is read when the decision's saliency map already carries its P(explored) (no pass of
        its own), when the gate finds it due, when ``every_s`` has passed, and on a run's last map;
        otherwise the last verdict stands.
        """
        shared = self._shared_probability(state)
        due = self.gate.due(state.known)
        if shared is None and not due and state.frontiers and not self._overdue(state.time_s):
            return self._verdict
        self.gate.mark(state.known)
        self._last_read_s = state.time_s
        if shared is not None:
            self.last_score, self.last_source = shared, "saliency"
        else:
            self.last_score, self.last_source = self._own_reading(state), "network"
        self._verdict = self.last_score >= self.config.threshold
        if self._verdict and self.first_explored_time_s is None:
            self.first_explored_time_s, self.first_explored_decision = state.time_s, state.decision
        return self._verdict

    def _own_reading(self, state: DecisionState) -> float:
        from explorekit.nn.cam import frozen_p_explored

        return frozen_p_explored(self.classifier, self.classifier.preprocess(self.classifier.render(state.known).image))

    def _overdue(self, time_s: float) -> bool:
        every_s, last = self.config.every_s, self._last_read_s
        return every_s is not None and last is not None and time_s - last >= every_s

    def _shared_probability(self, state: DecisionState) -> float | None:
        """P(explored) of this very map from the decision's saliency map, when it carries one from these weights.

        A provider that skipped its pass hands back the map object of an earlier decision; that one was
        weighed then, so only a new object is hashed against the grid (a full-grid digest per decision
        would cost 1–5 ms on the bundled maps).
        """
        from explorekit.nn.cam import ClassifierSaliencyMap

        saliency = state.saliency
        if saliency is self._seen_saliency:
            return None
        self._seen_saliency = saliency
        if (
            isinstance(saliency, ClassifierSaliencyMap)
            and saliency.p_explored is not None
            and saliency.weights_sha256 == self.classifier.weights_sha256
            and saliency.transform.size == (self.classifier.input_size, self.classifier.input_size)
            and saliency.grid_digest == grid_digest(state.known)
        ):
            return saliency.p_explored
        return None
