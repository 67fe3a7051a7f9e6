"""A frozen TorchScript copy of a classifier's feature extractor, for the forward-only CAM.

Tracing ``model.features`` at the classifier's input size and freezing it folds every BatchNorm into
its convolution; with oneDNN fusion on, the convolutions, SiLU activations and squeeze-excitation
products then run as fused kernels. On the 2-core benchmark machine this takes the 500 px forward pass
from about 220 to 155 ms and the 128 px one (the shipped checkpoint) from 33 to 15 ms. The activations
agree with the eager network to float rounding (about 1e-5 of their range, ``tests/test_cam.py``).
Building one costs 3–4 s, once per classifier and process: the copy is cached for the classifier's
lifetime, which a sweep's worker shares across its episodes.

TorchScript is deprecated upstream (a ``FutureWarning`` in torch 2.14, silenced here). It is used
because it is the one fusion path that pays at this size on a CPU: ``torch.compile`` took 72 s to
compile B1 on this machine and then ran the 128 px pass in 24 ms, against 15 ms here.
"""

from __future__ import annotations

import warnings
import weakref

import torch

from explorekit.nn.model import Classifier

_PROFILED_RUNS = 2
_FROZEN: weakref.WeakKeyDictionary[Classifier, dict[tuple[int, ...], torch.jit.ScriptModule]] = weakref.WeakKeyDictionary()


def frozen_features(classifier: Classifier, example: torch.Tensor) -> torch.jit.ScriptModule:
    """``classifier.module.features`` traced at ``example``'s shape and frozen; built once, then cached.

    A ``Classifier`` names fixed weights (its ``weights_sha256``), so the copy, which holds them as
    constants, stays valid for as long as the classifier lives.
    """
    shape = tuple(example.shape)
    per_shape = _FROZEN.setdefault(classifier, {})
    if shape not in per_shape:
        features = classifier.module.features
        if features.training:
            raise ValueError("frozen_features needs the classifier in eval mode: BatchNorm would use batch statistics")
        torch.jit.enable_onednn_fusion(True)
        with warnings.catch_warnings(), torch.no_grad():
            warnings.filterwarnings("ignore", category=FutureWarning, message=r"`torch\.jit\.")
            # check_trace would trace a second copy only to compare the two: about 50 MB more per worker.
            frozen = torch.jit.freeze(torch.jit.trace(features, example, check_trace=False))
            # TorchScript's profiling executor runs the first calls unfused, at other float rounding;
            # running them here makes the first CAM of a process equal to every later one.
            for _ in range(_PROFILED_RUNS):
                frozen(example)
            per_shape[shape] = frozen
    return per_shape[shape]
