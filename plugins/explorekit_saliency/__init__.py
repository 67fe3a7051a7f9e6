"""Built-in saliency providers: where S(f) comes from.

``none`` (S = 0), ``gradcam`` (the paper; forward-only where exact), ``gradcam_pp`` and the
``random`` ablation baseline. The classifier-based ones import torch only when built.
"""

from __future__ import annotations

from explorekit.hookspecs import hookimpl
from explorekit_saliency.gradcam import GradCamPlusPlusSaliency, GradCamSaliency
from explorekit_saliency.none import NoSaliency
from explorekit_saliency.random_cam import RandomSaliency


@hookimpl
def explorekit_register_saliency_providers() -> list[type]:
    return [NoSaliency, GradCamSaliency, GradCamPlusPlusSaliency, RandomSaliency]
