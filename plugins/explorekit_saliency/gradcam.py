"""The ``gradcam`` and ``gradcam_pp`` providers: Grad-CAM / Grad-CAM++ of the ``not-explored`` class."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from explorekit.nn.render import RenderedMap
from explorekit.validation import check_choice
from explorekit_saliency._classifier import ClassifierConfig, ClassifierSaliencyBase

if TYPE_CHECKING:
    from explorekit.nn.cam import CamMethod, CamResult

IMPLS = ("auto", "fast", "pytorch_grad_cam")


@dataclass
class CamConfig(ClassifierConfig):
    """The classifier options, with the CAM's layer and route.

    ``impl``: ``fast`` is the forward-only CAM, exact on the last feature block of EfficientNet
    (``explorekit.nn.cam``); ``pytorch_grad_cam`` runs the library (forward + backward); ``auto``
    takes ``fast`` where it is exact and the library elsewhere. ``torchscript`` runs the forward-only
    CAM through the classifier's frozen TorchScript copy (``explorekit.nn.frozen_features``: 1.4× faster at
    500 px, 2.2× at 128 px, equal to float rounding, 3–4 s to build once per process); ``false`` runs
    the eager network.
    """

    target_layer: str = "features.-1"
    impl: str = "auto"
    torchscript: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        check_choice("saliency.impl", self.impl, IMPLS)


class _CamSaliency(ClassifierSaliencyBase):
    """A class activation map of the ``not-explored`` class by ``method``, forward-only where that is exact."""

    method: ClassVar[CamMethod]
    Config = CamConfig

    def __init__(self, config: CamConfig, *, seed: int = 0) -> None:
        from explorekit.nn.cam import CamError, fast_path_problem, resolve_layer

        super().__init__(config, seed=seed)
        model = self.classifier.module
        problem = fast_path_problem(model, resolve_layer(model, config.target_layer))
        if config.impl == "fast" and problem:
            raise CamError(f"saliency.impl=fast is not exact for target_layer={config.target_layer!r}: {problem}")
        self.uses_fast_path = problem is None and config.impl != "pytorch_grad_cam"

    def _cam(self, rendered: RenderedMap) -> CamResult:
        from explorekit.nn.cam import fast_gradcam, library_cam

        x = self.classifier.preprocess(rendered.image)
        if self.uses_fast_path:
            return fast_gradcam(self.classifier, x, frozen=self.config.torchscript, method=self.method)
        return library_cam(self.classifier, x, self.method, self.config.target_layer)


class GradCamSaliency(_CamSaliency):
    """Grad-CAM of the termination classifier's ``not-explored`` class (the paper's saliency)."""

    name: ClassVar[str] = "gradcam"
    method: ClassVar[CamMethod] = "gradcam"


class GradCamPlusPlusSaliency(_CamSaliency):
    """Grad-CAM++ of the ``not-explored`` class: pixel-weighted gradients (Chattopadhay et al. 2018), as
    pytorch-grad-cam computes them; on the last feature block forward-only, as Grad-CAM."""

    name: ClassVar[str] = "gradcam_pp"
    method: ClassVar[CamMethod] = "gradcam_pp"
