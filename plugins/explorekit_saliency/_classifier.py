"""What the classifier-based providers share: option checks, scheduling and the paper's reuse rule.

Paper rule (§III-C): the heatmap is that of the ``not-explored`` class; once the classifier says
explored (P(explored) ≥ threshold) the last not-explored saliency map is reused. The returned map
still carries the *current* P(explored) and grid digest, so the ``cnn`` termination criterion can
take the verdict from it instead of running the network again.

torch is imported only when a provider is built, so importing the plugin stays cheap.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

from explorekit.engine.grid import OccupancyGrid
from explorekit.nn.recompute import RecomputeGate, check_pacing
from explorekit.nn.render import DEFAULT_SIZE, RenderedMap, grid_digest
from explorekit.nn.saliency import SaliencyMap, make_saliency_map
from explorekit.validation import ConfigError, check_range

if TYPE_CHECKING:
    from explorekit.nn.cam import CamResult, ClassifierSaliencyMap
    from explorekit.nn.model import Classifier


@dataclass
class ClassifierConfig:
    """Options common to providers that run the termination classifier.

    ``checkpoint``: the checkpoint file (``None`` → ``explorekit.nn.model.DEFAULT_CHECKPOINT``).
    ``theta``: the saliency-area threshold θ. ``threshold``: P(explored) at or above which the map
    counts as explored and the last not-explored saliency is reused. ``every_k``: recompute on
    every k-th call only, returning the previous map in between. ``recompute_fraction``: recompute
    only when more than this fraction of the known cells changed since the last computation (0, the
    paper: every call; ``explorekit.nn.recompute``). Set it with ``classifier.recompute_fraction``
    so that the ``cnn`` criterion skips the same decisions and no pass is run for it alone.
    ``image_size``: the rendered image side (``None`` → the checkpoint's input size; any other size is
    a ``ConfigError`` when a checkpoint is read).
    """

    checkpoint: str | None = None
    theta: float = 0.1
    threshold: float = 0.5
    every_k: int = 1
    recompute_fraction: float = 0.0
    image_size: int | None = None

    def __post_init__(self) -> None:
        check_range("saliency.theta", self.theta, low=0.0, high=1.0)
        check_range("saliency.threshold", self.threshold, low=0.0, high=1.0)
        check_pacing("saliency", self.every_k, self.recompute_fraction)
        if self.image_size is not None:
            check_range("saliency.image_size", self.image_size, low=32, high=4096, integer=True)


class ClassifierSaliencyBase:
    """Renders the known grid, runs ``_cam`` every k-th call and applies the paper's reuse rule."""

    def __init__(self, config: ClassifierConfig, *, seed: int = 0, use_classifier: bool = True) -> None:
        from explorekit.nn.model import get_classifier

        self.config = config
        self.seed = seed
        self.classifier: Classifier | None = get_classifier(config.checkpoint) if use_classifier else None
        trained_size = self.classifier.input_size if self.classifier else None
        self.image_size: int = config.image_size or trained_size or DEFAULT_SIZE
        if trained_size is not None and self.image_size != trained_size:
            raise ConfigError(
                f"saliency.image_size={self.image_size} differs from the input size {trained_size} of the checkpoint "
                f"{self.classifier.path}; the classifier reads its own size: leave saliency.image_size=null"
            )
        self.gate = RecomputeGate("saliency", config.every_k, config.recompute_fraction)
        self._last: SaliencyMap | None = None
        self._last_not_explored: ClassifierSaliencyMap | None = None

    def _cam(self, rendered: RenderedMap) -> CamResult:
        raise NotImplementedError

    def render(self, known: OccupancyGrid) -> RenderedMap:
        """The classifier image of ``known``, drawn as the checkpoint's training images were."""
        assert self.classifier is not None
        return self.classifier.render(known)

    def compute(self, known: OccupancyGrid) -> SaliencyMap | None:
        """The saliency of ``known``, recomputed when the gate finds it due (every call by default)."""
        if self.gate.due(known):
            self._last = self._fresh(known)
            self.gate.mark(known)
        assert self._last is not None
        return self._last

    def _fresh(self, known: OccupancyGrid) -> SaliencyMap:
        """The not-explored saliency of ``known``, or the last one once the classifier says explored."""
        from explorekit.nn.cam import ClassifierSaliencyMap

        assert self.classifier is not None
        rendered = self.render(known)
        result = self._cam(rendered)
        digest = grid_digest(known)
        explored = result.p_explored >= self.config.threshold
        if explored and self._last_not_explored is not None:
            return dataclasses.replace(self._last_not_explored, p_explored=result.p_explored, grid_digest=digest, reused=True)
        fresh = make_saliency_map(result.heat, rendered.transform, self.config.theta, result.p_explored)
        out = ClassifierSaliencyMap.tag(fresh, weights_sha256=self.classifier.weights_sha256, grid_digest=digest)
        if not explored:
            self._last_not_explored = out
        return out
