"""A learned frontier-choice policy on disk: a TorchScript module plus the observation it was trained on.

The module is called on one decision's observation (``explorekit.frontier_observation``) with a batch
dimension of 1, as ``module(map, frontiers, mask, pose)``: ``map`` float32 1 × 1 × S × S in grey levels
(0–255; 1 × 1 × 0 × 0 when the policy was trained without it), ``frontiers`` float32 1 × K × 4,
``mask`` float32 1 × K (1 for a filled slot) and ``pose`` float32 1 × 3. It returns 1 × K scores,
higher is better; the scores of empty slots are ignored. The file is ``torch.jit.save``'s, with the
observation settings stored beside the module (``explorekit_policy.json``), so that the ``policy``
strategy builds exactly the observation the policy was trained on. torch is imported here: import
this module only where a policy is saved or run.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from explorekit.frontier_observation import FEATURES, ObservationSettings
from explorekit.validation import ConfigError

FORMAT = "explorekit-policy"
FORMAT_VERSION = 1
METADATA_FILE = "explorekit_policy.json"


@contextmanager
def _torchscript() -> Iterator[None]:
    """Silence torch's deprecation notice of TorchScript: it is still the format that loads without the
    policy class's source, which a ``policy`` run must not need."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"`torch\.jit\.\w+` is deprecated", category=FutureWarning)
        yield


class PolicyFileError(ConfigError):
    """A policy file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class Policy:
    """A loaded policy: the TorchScript module and the observation settings it expects."""

    module: torch.jit.ScriptModule
    settings: ObservationSettings
    path: Path

    def scores(self, image: np.ndarray | None, features: np.ndarray, mask: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """The module's score of every slot (float64, K), for one observation."""
        image_t = torch.zeros((1, 1, 0, 0)) if image is None else torch.from_numpy(image.astype(np.float32))[None]
        with torch.inference_mode():
            out = self.module(image_t, torch.from_numpy(features)[None], torch.from_numpy(mask.astype(np.float32))[None],
                              torch.from_numpy(pose)[None])
        k = self.settings.max_frontiers
        if not isinstance(out, torch.Tensor) or tuple(out.shape) != (1, k):
            shape = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
            raise PolicyFileError(f"policy {self.path} returned {shape}, expected scores of shape (1, {k})")
        return out[0].double().numpy()


def save_policy(module: torch.nn.Module, path: str | Path, settings: ObservationSettings) -> Path:
    """Script ``module`` (unless it is already TorchScript) and save it with ``settings`` to ``path``."""
    with _torchscript():
        scripted = module if isinstance(module, torch.jit.ScriptModule) else torch.jit.script(module)
    metadata = {"format": FORMAT, "format_version": FORMAT_VERSION, "features": list(FEATURES), "observation": asdict(settings)}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _torchscript():
        torch.jit.save(scripted, str(path), _extra_files={METADATA_FILE: json.dumps(metadata)})
    return path


def load_policy(path: str | Path) -> Policy:
    """Load a file written by ``save_policy``; anything else is a ``PolicyFileError`` that says what is wrong."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise PolicyFileError(f"policy file {path} does not exist (save one with explorekit.policy_file.save_policy)")
    extra = {METADATA_FILE: ""}
    try:
        with _torchscript():
            module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
    except Exception as exc:  # noqa: BLE001 - torch raises several types for a file that is not TorchScript
        detail = str(exc).splitlines()[0] if str(exc) else ""
        raise PolicyFileError(f"policy file {path} is not a TorchScript module ({type(exc).__name__}: {detail})") from None
    try:
        metadata = json.loads(extra[METADATA_FILE] or "null")
    except json.JSONDecodeError:
        metadata = None
    if not isinstance(metadata, dict) or metadata.get("format") != FORMAT:
        raise PolicyFileError(f"policy file {path} has no {METADATA_FILE}: save it with explorekit.policy_file.save_policy")
    if metadata.get("format_version") != FORMAT_VERSION or metadata.get("features") != list(FEATURES):
        raise PolicyFileError(f"policy file {path} is format {metadata.get('format_version')} with features {metadata.get('features')}; "
                              f"this explorekit reads format {FORMAT_VERSION} with features {list(FEATURES)}")
    module.eval()
    return Policy(module, ObservationSettings(**metadata["observation"]), path)
