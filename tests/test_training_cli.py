"""Issue 19, item 4: retraining cannot overwrite the shipped model, and the training commands explain
their keys.

The overwrite guard runs before any data is read, so these tests point it at real files (the shipped
checkpoint, a checkpoint in a run folder) without training.
"""

from __future__ import annotations

import shutil

import pytest

from explorekit.validation import ConfigError
from training.conf_io import load_config
from training.train import SHIPPED_MODELS, check_overwrite
from training.train import main as train_main


def test_the_default_config_writes_into_its_own_run_folder():
    cfg = load_config("train", [])
    assert cfg["checkpoint_out"] == f"{cfg['output_dir']}/termination_b1.pt"
    assert cfg["output_dir"].startswith("training_runs/") and cfg["overwrite"] is False


def test_no_arguments_cannot_overwrite_the_shipped_model():
    cfg = load_config("train", ["checkpoint_out=explorekit/data/termination_b1.pt"])
    assert (SHIPPED_MODELS / "termination_b1.pt").is_file()
    with pytest.raises(ConfigError, match="is a model shipped with explorekit; .* or add overwrite=true"):
        check_overwrite(cfg)
    # even when the run's folder is explorekit/data itself
    with pytest.raises(ConfigError, match="shipped with explorekit"):
        check_overwrite({**cfg, "output_dir": "explorekit/data"})
    check_overwrite({**cfg, "overwrite": True})


def test_a_run_rewrites_its_own_checkpoint_but_no_other(tmp_path):
    run = tmp_path / "stage9c"
    run.mkdir()
    shutil.copy(SHIPPED_MODELS / "termination_b1.pt", run / "termination_b1.pt")
    own = {"output_dir": str(run), "checkpoint_out": str(run / "termination_b1.pt"), "overwrite": False}
    check_overwrite(own)  # the resume command of a run rewrites its own checkpoint
    other = {**own, "output_dir": str(tmp_path / "another_run")}
    with pytest.raises(ConfigError, match=r"exists and lies outside output_dir=.*another_run; choose another file"):
        check_overwrite(other)
    check_overwrite({**other, "overwrite": True})
    check_overwrite({**other, "checkpoint_out": str(tmp_path / "new.pt")})  # a new file is always written


def test_the_refusal_is_exit_2_before_any_work(tmp_path, capsys):
    code = train_main([f"dataset_dir={tmp_path / 'no_data'}", f"output_dir={tmp_path / 'run'}",
                       "checkpoint_out=explorekit/data/termination_b1.pt", "mlflow.enabled=false"])
    assert code == 2
    assert "training.train: error: checkpoint_out=explorekit/data/termination_b1.pt is a model shipped" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("module", "name"), [("training.train", "train"), ("training.generate", "generate")])
def test_help_prints_the_keys_of_the_config(capsys, module, name):
    import importlib

    assert importlib.import_module(module).main(["--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: python -m {module} [--config-name=NAME] [key=value ...]")
    assert ("configs: generate, generate_sim9c, generate_simclean, generate_simpub, generate_simpubclean, generate_simwide, "
            "generate_simwideclean, generate_simwider, generate_tiny, generate_tiny_heldout, train, train_tiny") in out
    assert "dataset_dir:" in out and "Traceback" not in out
    if name == "train":
        assert "checkpoint_out: ${output_dir}/termination_b1.pt" in out and "overwrite: false" in out
