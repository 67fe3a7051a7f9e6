"""The ``random`` provider: a seeded ablation baseline with Grad-CAM's value statistics and no relation to the map.

How the heatmap is made. A Grad-CAM of EfficientNet-B1 is a map on the last feature grid
(input side / output stride, e.g. 16 × 16 at 256 px with stride 16) upsampled bilinearly. The random
heatmap is built at the same scale: i.i.d. N(0, 1) values on a ``blob_cells``² grid (by default the
checkpoint's CAM grid), bilinearly resized to the image. Then, per ``statistics``:

* ``match_gradcam`` (default): the classifier's forward-only Grad-CAM of the *same* map is
  computed, and its values are handed out to the random field's pixels by rank (exact histogram
  matching: the random heatmap holds the very same multiset of values). Value statistics, the
  area fraction above θ and P(explored) thus match the Grad-CAM provider decision by decision,
  while the layout is noise. The paper's reuse-after-explored rule applies as for ``gradcam``.
* ``relu_field``: no network. The field goes through Grad-CAM's own post-processing (ReLU,
  min-max, resize, min-max), which gives CAM-like statistics (a mass of zeros, maximum 1);
  P(explored) is unknown (``None``), so it never reuses.

The draws come from ``numpy.random.default_rng(seed)``: the same seed gives the same sequence of
heatmaps, other seeds other ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import cv2
import numpy as np

from explorekit.engine.grid import OccupancyGrid
from explorekit.nn.render import RenderedMap, fit_transform
from explorekit.nn.saliency import SaliencyMap, make_saliency_map
from explorekit.validation import check_choice, check_range
from explorekit_saliency._classifier import ClassifierConfig, ClassifierSaliencyBase

if TYPE_CHECKING:
    from explorekit.nn.cam import CamResult

STATISTICS = ("match_gradcam", "relu_field")
FEATURE_STRIDE = 32


class RandomSaliency(ClassifierSaliencyBase):
    """Random blobs with the value distribution of Grad-CAM maps, for ablations (see the module doc)."""

    name: ClassVar[str] = "random"

    @dataclass
    class Config(ClassifierConfig):
        statistics: str = "match_gradcam"
        blob_cells: int | None = None

        def __post_init__(self) -> None:
            super().__post_init__()
            check_choice("saliency.statistics", self.statistics, STATISTICS)
            if self.blob_cells is not None:
                check_range("saliency.blob_cells", self.blob_cells, low=1, high=4096, integer=True)

    def __init__(self, config: RandomSaliency.Config, *, seed: int = 0) -> None:
        super().__init__(config, seed=seed, use_classifier=config.statistics == "match_gradcam")
        self.rng = np.random.default_rng(seed)
        grid = self.classifier.cam_grid if self.classifier else math.ceil(self.image_size / FEATURE_STRIDE)
        self.blob_cells = config.blob_cells or grid

    def random_noise(self) -> np.ndarray:
        """The next blob_cells² grid of i.i.d. N(0, 1) values."""
        return self.rng.standard_normal((self.blob_cells, self.blob_cells)).astype(np.float32)

    def _cam(self, rendered: RenderedMap) -> CamResult:
        from explorekit.nn.cam import CamResult, fast_gradcam

        assert self.classifier is not None
        reference = fast_gradcam(self.classifier, self.classifier.preprocess(rendered.image))
        field = cv2.resize(self.random_noise(), (self.image_size, self.image_size), interpolation=cv2.INTER_LINEAR)
        heat = np.empty(field.size, dtype=np.float32)
        heat[np.argsort(field, axis=None, kind="stable")] = np.sort(reference.heat, axis=None)
        return CamResult(heat=heat.reshape(field.shape), logits=reference.logits, p_explored=reference.p_explored)

    def _fresh(self, known: OccupancyGrid) -> SaliencyMap:
        if self.config.statistics == "match_gradcam":
            return super()._fresh(known)
        from explorekit.nn.cam import normalise_like_library

        heat = normalise_like_library(self.random_noise(), (self.image_size, self.image_size))
        return make_saliency_map(heat, fit_transform(known, self.image_size), self.config.theta, None)
