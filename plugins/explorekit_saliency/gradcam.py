"""The ``gradcam`` and ``gradcam_pp`` providers: Grad-CAM / Grad-CAM++ of the ``not-explored`` class."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from explorekit.nn.render import RenderedMap
from explorekit.validation import check_choice
from explorekit_saliency._classifier import ClassifierConfig, ClassifierSaliencyBase

if TYPE_CHECKING:
    from explorekit.nn.cam import CamResult

IMPLS = ("auto", "fast", "pytorch_grad_cam")


class GradCamSaliency(ClassifierSaliencyBase):
    """Grad-CAM of the termination classifier's ``not-explored`` class (the paper's saliency).

    ``impl``: ``fast`` is the forward-only CAM, exact on the last feature block of EfficientNet
    (see ``explorekit.nn.cam``); ``pytorch_grad_cam`` runs the library (forward + backward); ``auto``
    takes ``fast`` where it is exact and the library elsewhere. ``torchscript`` runs the forward-only
    CAM through the classifier's frozen TorchScript copy (``explorekit.nn.frozen_features``: 1.4× faster at
    500 px, 2.2× at 128 px, equal to float rounding, 3–4 s to build once per process); ``false`` runs
    the eager network.
    """

    name: ClassVar[str] = "gradcam"

    @dataclass
    class Config(ClassifierConfig):
        target_layer: str = "features.-1"
        impl: str = "auto"
        torchscript: bool = True

        def __post_init__(self) -> None:
            super().__post_init__()
            check_choice("saliency.impl", self.impl, IMPLS)

    def __init__(self, config: GradCamSaliency.Config, *, seed: int = 0) -> None:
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
            return fast_gradcam(self.classifier, x, frozen=self.config.torchscript)
        return library_cam(self.classifier, x, "gradcam", self.config.target_layer)


class GradCamPlusPlusSaliency(ClassifierSaliencyBase):
    """pytorch-grad-cam's Grad-CAM++ of the ``not-explored`` class (no forward-only shortcut exists)."""

    name: ClassVar[str] = "gradcam_pp"

    @dataclass
    class Config(ClassifierConfig):
        target_layer: str = "features.-1"

    def __init__(self, config: GradCamPlusPlusSaliency.Config, *, seed: int = 0) -> None:
        from explorekit.nn.cam import resolve_layer

        super().__init__(config, seed=seed)
        resolve_layer(self.classifier.module, config.target_layer)

    def _cam(self, rendered: RenderedMap) -> CamResult:
        from explorekit.nn.cam import library_cam

        x = self.classifier.preprocess(rendered.image)
        return library_cam(self.classifier, x, "gradcam_pp", self.config.target_layer)
