"""Issue 6: the same config and seed give the same curve, decision log and result, whatever process
or launcher runs them; saliency on CPU is deterministic for a fixed checkpoint."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cnn_fixtures import make_checkpoint

EXPLOREKIT = str(Path(sys.executable).with_name("explorekit"))
VOLATILE = {"wall_time_s", "timings_s", "peak_rss_mb", "config"}  # measurements of the process, not of the episode


def comparable(folder: Path) -> tuple[bytes, bytes, dict]:
    summary = json.loads((folder / "result.json").read_text())
    return ((folder / "curve.csv").read_bytes(), (folder / "decisions.jsonl").read_bytes(),
            {k: v for k, v in summary.items() if k not in VOLATILE})


@pytest.mark.slow
def test_single_basic_and_joblib_launchers_agree_byte_for_byte(tmp_path):
    common = ["map=kth_50052751", "strategy=ig", "seed=4", "tracking=none"]
    subprocess.run([EXPLOREKIT, "run", *common, f"output_dir={tmp_path / 'single'}", f"hydra.run.dir={tmp_path / 'h'}"],
                   check=True, capture_output=True, cwd=tmp_path)
    subprocess.run([EXPLOREKIT, "run", "-m", *common, f"hydra.sweep.dir={tmp_path / 'basic'}"],
                   check=True, capture_output=True, cwd=tmp_path)
    subprocess.run([EXPLOREKIT, "run", "-m", *common, "hydra/launcher=joblib", f"hydra.sweep.dir={tmp_path / 'joblib'}"],
                   check=True, capture_output=True, cwd=tmp_path)
    single = comparable(tmp_path / "single")
    assert comparable(tmp_path / "basic" / "0") == single
    assert comparable(tmp_path / "joblib" / "0") == single


SALIENCY_SCRIPT = """
import sys, numpy as np
sys.path.insert(0, {tests!r})
from cnn_fixtures import kth_grid, partially_known
from explorekit.plugins import default_registry
cls = default_registry().get("saliency", "gradcam")
provider = cls(cls.Config(checkpoint={checkpoint!r}), seed=0)
s = provider.compute(partially_known(kth_grid(), 15.0))
np.save({out!r}, np.stack([s.heat, s.values.astype(np.float32)]))
"""


def test_saliency_on_cpu_is_deterministic_across_processes(tmp_path):
    checkpoint = make_checkpoint(tmp_path / "b1.pt", input_size=128)
    outs = []
    for i in range(2):
        out = tmp_path / f"s{i}.npy"
        script = SALIENCY_SCRIPT.format(tests=str(Path(__file__).parent), checkpoint=str(checkpoint), out=str(out))
        subprocess.run([sys.executable, "-c", script], check=True, capture_output=True)
        outs.append(np.load(out))
    assert np.array_equal(outs[0], outs[1])
    assert outs[0][0].max() == pytest.approx(1.0) and outs[0][0].min() >= 0.0
