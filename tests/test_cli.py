"""The console entry point: runs, listings and clear errors with a non-zero exit for bad input."""

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from explorekit.results import read_decisions

EXPLOREKIT = str(Path(sys.executable).with_name("explorekit"))


def run_cli(tmp_path, *args):
    return subprocess.run([EXPLOREKIT, "run", "tracking=none", f"hydra.run.dir={tmp_path / 'h'}", *args],
                          capture_output=True, text=True, cwd=tmp_path)


def test_help_and_plugins_listing():
    out = subprocess.run([EXPLOREKIT, "--help"], capture_output=True, text=True, check=True).stdout
    assert "run" in out and "plugins" in out
    listing = subprocess.run([EXPLOREKIT, "plugins"], capture_output=True, text=True, check=True).stdout
    for kind, name in [("strategy", "nf"), ("strategy", "ig_star"), ("saliency", "none"), ("termination", "time_budget"),
                       ("simulator", "grid2d"), ("map_source", "bundled")]:
        assert any(line.split()[:2] == [kind, name] for line in listing.splitlines()), (kind, name)


def test_one_run_prints_the_table_and_writes_its_files(tmp_path):
    proc = run_cli(tmp_path, "map=kth_50052754", "strategy=ig", "seed=3", f"output_dir={tmp_path / 'o'}")
    assert proc.returncode == 0, proc.stderr
    assert "A_30" in proc.stdout and "A_99" in proc.stdout and "path (m)" in proc.stdout and "wall (s)" in proc.stdout
    for name in ("result.json", "curve.csv", "decisions.jsonl", "final_map.png"):
        assert (tmp_path / "o" / name).exists(), name
    result = json.loads((tmp_path / "o" / "result.json").read_text())
    assert result["seed"] == 3 and result["config"]["strategy"]["name"] == "ig"
    image = cv2.imread(str(tmp_path / "o" / "final_map.png"))
    height, width = image.shape[:2]
    assert width >= 786 and height >= 256 + 60  # the 256 x 786 grid at a pixel per cell or more, with title and legend


def test_the_default_experiment_records_t_bar_with_the_shipped_checkpoint(tmp_path):
    """What `make run` runs: NF on kth_50052750 with the cnn criterion in record mode."""
    proc = run_cli(tmp_path, "+experiment=default", "runner.progress=false", f"output_dir={tmp_path / 'o'}")
    assert proc.returncode == 0, proc.stderr
    assert "T_bar" in proc.stdout
    result = json.loads((tmp_path / "o" / "result.json").read_text())
    assert result["map_id"] == "kth_50052750" and result["config"]["strategy"]["name"] == "nf"
    assert "cnn" in result["triggers"] and result["config"]["termination"]["cnn"]["checkpoint"] is None
    assert result["status"] == "frontiers_exhausted" and result["final_coverage"] > 0.99
    decisions = read_decisions(tmp_path / "o" / "decisions.jsonl")
    scores = [d["termination_scores"]["cnn"] for d in decisions]
    assert len(scores) == len(decisions) and all(0.0 <= p <= 1.0 for p in scores)
    first = next((i for i, d in enumerate(decisions) if d["termination_scores"]["cnn"] >= 0.5), None)
    assert result["t_bar"] is not None and first is not None and first > 0
    # a decision's score is of the map it started from, when the previous decision ended
    assert result["t_bar"] == pytest.approx(decisions[first - 1]["time_s"])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["strategy.alpha=1.5"], "strategy.alpha=1.5 is outside the allowed range [0.0, 1.0]"),
        (["strategy.alpha=-0.1"], "strategy.alpha=-0.1 is outside the allowed range"),
        (["strategy.name=frontier_magic"], "unknown strategy 'frontier_magic'; known strategy names: ig, ig_star, nf"),
        (["saliency.name=nope"], "unknown saliency 'nope'; known saliency names:"),
        (["simulator.speed_mps=0"], "simulator.speed_mps=0.0 is outside the allowed range (0.0, inf]"),
        (["simulator.lidar.beams=0"], "simulator.lidar.beams=0 is outside the allowed range [1, inf]"),
        (["+strategy.colour=red"], "strategy.colour: Key 'colour' not in"),
        (["strategy.alpha=abc"], "strategy.alpha: Value 'abc' of type 'str' could not be converted to Float"),
        (["map.start=[0.05,0.05,0]"], "lies in an obstacle"),
        (["map.start=[500,1,0]"], "lies outside the map"),
        (["map.id=kth_000"], "map.id='kth_000' is not a bundled map; bundled maps: kth_50010535_PLAN1"),
    ],
)
def test_bad_input_gets_a_clear_error_and_non_zero_exit(tmp_path, args, message):
    proc = run_cli(tmp_path, "map=kth_50052751", *args)
    assert proc.returncode != 0
    assert message in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


def test_an_unreadable_or_inconsistent_map_file_is_refused(tmp_path):
    folder = tmp_path / "m"
    folder.mkdir()
    (folder / "b.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    (folder / "b.yaml").write_text("image: b.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    proc = run_cli(tmp_path, "map=map_server", f"map.path={folder / 'b.yaml'}")
    assert proc.returncode != 0 and "b.yaml: field 'image'" in proc.stderr and "corrupt" in proc.stderr
    cv2.imwrite(str(folder / "c.png"), np.full((20, 20), 254, np.uint8))
    (folder / "c.yaml").write_text("image: c.png\nresolution: -1\norigin: [0, 0, 0]\n")
    proc = run_cli(tmp_path, "map=map_server", f"map.path={folder / 'c.yaml'}")
    assert proc.returncode != 0 and "field 'resolution': must be > 0" in proc.stderr


def test_a_map_server_folder_runs_with_an_explicit_start(tmp_path):
    pixels = np.zeros((60, 100), np.uint8)
    pixels[5:55, 5:45] = 254
    pixels[5:55, 55:95] = 254
    pixels[28:33, 45:55] = 254  # a door between two rooms
    folder = tmp_path / "m"
    folder.mkdir()
    cv2.imwrite(str(folder / "two_rooms.png"), pixels)
    (folder / "two_rooms.yaml").write_text("image: two_rooms.png\nresolution: 0.1\norigin: [0, 0, 0]\n")
    proc = run_cli(tmp_path, "map=map_server", f"map.path={folder / 'two_rooms.yaml'}", "map.start=[2.0,3.0,0.0]",
                   f"output_dir={tmp_path / 'o'}")
    assert proc.returncode == 0, proc.stderr
    result = json.loads((tmp_path / "o" / "result.json").read_text())
    assert result["map_id"] == "two_rooms" and result["final_coverage"] > 0.99
    assert result["status"] == "frontiers_exhausted"
