"""predict-termination, saliency-agreement and one-class evaluate-termination on the real maps in shared/.

The real sequences and the published KTH + MIT collection live in ``shared/maps`` beside the repository;
the tests skip, saying so, where it is missing. All use the shipped checkpoint.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from explorekit.cli import main as cli_main
from explorekit.nn.model import load_checkpoint
from explorekit.nn.render import read_map_image
from training.evaluate import main as evaluate_main
from training.predict import (
    find_map_files,
    heat_in_source,
    heat_to_grey,
    new_output_dir,
    not_explored_cam,
    saliency_agreement,
    snapshot_runs,
)
from training.predict import main as predict_main

SHARED = Path(__file__).resolve().parents[2] / "shared" / "maps"
SEQUENCES = SHARED / "real_sequences"
PUBLISHED = SHARED / "published_kth_mit"
RUNS = ("intel", "fr79", "maguayo")

needs_sequences = pytest.mark.skipif(not all((SEQUENCES / run).is_dir() for run in RUNS),
                                     reason=f"the real sequences {RUNS} are not in {SEQUENCES}")
needs_published = pytest.mark.skipif(not (PUBLISHED / "saliency").is_dir(),
                                     reason=f"the published KTH + MIT collection is not in {PUBLISHED}")


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def classifier():
    return load_checkpoint()


@needs_sequences
def test_predict_termination_scores_the_three_real_runs_into_a_new_outputs_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert predict_main([str(SEQUENCES / run) for run in RUNS]) == 0
    (out,) = (tmp_path / "outputs" / "predict-termination").iterdir()
    rows = _rows(out / "probabilities.csv")
    pngs = sorted(str(p) for run in RUNS for p in (SEQUENCES / run).glob("*.png"))
    assert list(rows[0]) == ["path", "p_explored"]
    assert sorted(r["path"] for r in rows) == pngs
    assert all(0.0 <= float(r["p_explored"]) <= 1.0 for r in rows)
    plots = sorted(p.name for p in (out / "plots").iterdir())
    assert plots == sorted(f"{run}_snapshot_N.png" for run in RUNS)
    assert all(cv2.imread(str(out / "plots" / name)) is not None for name in plots)
    printed = capsys.readouterr().out
    assert all(f"{run}/snapshot_*: {len(list((SEQUENCES / run).glob('*.png')))} snapshots" in printed for run in RUNS)


@needs_sequences
def test_saliency_is_written_in_each_input_images_frame(tmp_path, classifier):
    # Same file name in two runs of different sizes; fr79's is a map whose CAM is all zero.
    images = [SEQUENCES / "intel" / "snapshot_15.png", SEQUENCES / "fr79" / "snapshot_15.png"]
    assert predict_main([*map(str, images), "--saliency", "--out", str(tmp_path)]) == 0
    written = [tmp_path / "saliency" / image.parent.name / image.name for image in images]
    assert sorted((tmp_path / "saliency").rglob("*.png")) == sorted(written)
    p = {r["path"]: float(r["p_explored"]) for r in _rows(tmp_path / "probabilities.csv")}
    rng = np.random.default_rng(0)
    for image, path in zip(images, written):
        source = read_map_image(image)
        heat = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        assert heat.dtype == np.uint8 and heat.shape == source.shape
        framed = classifier.frame(source)
        cam = not_explored_cam(classifier, framed.image)
        assert p[str(image)] == pytest.approx(cam.p_explored, abs=1e-6)
        model_heat = heat_to_grey(cam.heat)
        for r, c in zip(rng.integers(0, source.shape[0], 300), rng.integers(0, source.shape[1], 300)):
            pixel = framed.transform.cell_to_pixel(r, c)
            assert heat[r, c] == (model_heat[pixel] if framed.transform.contains_pixel(*pixel) else 0)
    assert cv2.imread(str(written[0]), cv2.IMREAD_UNCHANGED).max() == 255


@needs_published
def test_runs_of_the_published_names_span_both_label_folders():
    files = find_map_files([PUBLISHED])
    runs = {run.label: run for run in snapshot_runs(files)}
    run = runs["published_kth_mit/0510025537_Layout1_PLAN3@run1@*Map"]
    names = [files[i].name for i in run.indices]
    assert run.numbers == sorted(run.numbers) and run.numbers[0] == 0.0
    assert {name.split("/")[0] for name in names} == {"EXPLORED", "NOT_EXPLORED"}
    assert sum(len(r.indices) for r in runs.values()) == len(files)


@needs_published
@pytest.mark.parametrize("present, missing, not_computable", [
    ("EXPLORED", "NOT_EXPLORED", ["precision", "f1", "roc_auc", "average_precision", "false_explored_rate"]),
    ("NOT_EXPLORED", "EXPLORED", ["precision", "f1", "roc_auc", "average_precision", "recall"]),
])
def test_evaluate_termination_on_one_class_reports_what_it_can(tmp_path, monkeypatch, capsys, present, missing, not_computable):
    folder = tmp_path / "one-class" / present
    folder.mkdir(parents=True)
    for image in sorted((PUBLISHED / present).glob("*.png"))[:4]:
        shutil.copy(image, folder)
    monkeypatch.chdir(tmp_path)
    assert evaluate_main([str(folder.parent)]) == 0
    printed = capsys.readouterr().out
    assert "accuracy=" in printed and "share_called_explored=" in printed and "confusion: tn=" in printed
    assert f"cannot compute {', '.join(not_computable)}: the folder has no {missing}/ images" in printed
    (out,) = (tmp_path / "outputs" / "evaluate-termination").iterdir()
    metrics = json.loads((out / "metrics.json").read_text())
    (tn, fp), (fn, tp) = metrics["confusion"]
    assert tn + fp + fn + tp == 4 and metrics["accuracy"] == (tn + tp) / 4
    assert metrics["share_called_explored"] == (tp + fp) / 4
    assert sorted(metrics["not_computable"]) == sorted(not_computable)
    assert all(metrics[name] is None for name in not_computable)
    assert len(_rows(out / "probabilities.csv")) == 4


@needs_sequences
def test_bad_paths_and_unreadable_images_exit_2_naming_them(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as missing:
        cli_main(["predict-termination", str(SEQUENCES / "intel"), "no-such-folder"])
    assert missing.value.code == 2 and "no-such-folder does not exist" in capsys.readouterr().err
    broken = tmp_path / "run"
    broken.mkdir()
    shutil.copy(SEQUENCES / "intel" / "snapshot_02.png", broken)
    (broken / "snapshot_03.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    with pytest.raises(SystemExit) as unreadable:
        cli_main(["predict-termination", str(broken)])
    err = capsys.readouterr().err
    assert unreadable.value.code == 2 and "1 of 2 images cannot be used" in err and "snapshot_03.png" in err
    assert not (tmp_path / "outputs").exists()


def test_default_output_folders_are_new_on_every_call(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    folders = [new_output_dir("predict-termination") for _ in range(3)]
    assert len(set(folders)) == 3
    assert all(f.is_dir() and not any(f.iterdir()) and f.parent == Path("outputs/predict-termination") for f in folders)


@needs_published
def test_saliency_agreement_on_the_val_rows_of_a_manifest(tmp_path, classifier):
    dataset = tmp_path / "dataset"
    dataset.mkdir()
    (dataset / "images").symlink_to(PUBLISHED, target_is_directory=True)
    names = ["NOT_EXPLORED/0510032216_A-40@run1@2.0Map.png", "EXPLORED/0510032216_A-40@run1@6.0Map.png",
             "NOT_EXPLORED/0510032216_A-40@run1@0Map.png"]
    with (dataset / "manifest.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["path", "split", "label"])
        writer.writerows([[f"images/{name}", "val", ""] for name in names] + [["images/EXPLORED/absent.png", "train", ""]])
    report = saliency_agreement(dataset / "manifest.csv", out_dir=tmp_path / "out", overlays=2)
    assert report.names == [Path(name).name for name in names]
    assert [r["path"] for r in _rows(report.table_csv)] == [(dataset / "images" / name).as_posix() for name in names]
    finite = report.pearson[np.isfinite(report.pearson)]
    assert len(finite) >= 1 and np.all(np.abs(finite) <= 1.0)
    assert report.median_pearson == pytest.approx(float(np.median(finite)))
    framed = classifier.frame(read_map_image(PUBLISHED / names[0]))
    ours = heat_in_source(not_explored_cam(classifier, framed.image).heat, framed.transform, (500, 500))
    theirs = read_map_image(PUBLISHED / "saliency" / Path(names[0]).name)
    expected = np.corrcoef(cv2.resize(ours, (125, 125), interpolation=cv2.INTER_AREA).ravel(), theirs.ravel())[0, 1]
    assert report.pearson[0] == pytest.approx(expected, abs=1e-6)
    assert cv2.imread(str(report.overlay_png)) is not None
