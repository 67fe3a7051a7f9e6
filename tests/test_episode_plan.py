"""The episode plan of dataset generation: noisy runs from ``realism``, then clean runs on the simulator's LiDAR."""

from collections import Counter

import pytest

from explorekit.validation import ConfigError
from training.conf_io import load_config
from training.generate import plan_episodes


def _plan(**clean: int):
    cfg = load_config("generate", [])
    for key, value in clean.items():
        cfg["splits"]["train"][key] = value
    return [e for e in plan_episodes(cfg) if e.building.split == "train"]


def test_clean_runs_follow_the_noisy_ones_and_leave_them_unchanged():
    noisy_only = _plan(procedural_clean_runs=0, kth_clean_runs=0, kth_tile_clean_runs=0)
    with_clean = _plan(procedural_clean_runs=0, kth_clean_runs=2, kth_tile_clean_runs=0)
    assert all(e.lidar for e in noisy_only)
    assert [e for e in with_clean if e.lidar] == noisy_only
    clean = [e for e in with_clean if not e.lidar]
    kth = load_config("generate", [])["splits"]["train"]["kth"]
    assert sorted((e.building.building_id, e.run) for e in clean) == sorted((b, r) for b in kth for r in (1, 2))
    assert len({e.episode_id for e in with_clean}) == len(with_clean)


def test_noisy_runs_draw_their_lidar_within_the_realism_ranges():
    cfg = load_config("generate", [])
    realism = cfg["realism"]
    for e in _plan():
        if e.lidar:
            assert realism["noise_sigma_m"][0] <= e.lidar["noise_sigma_m"] <= realism["noise_sigma_m"][1]
            assert realism["dropout"][0] <= e.lidar["dropout"] <= realism["dropout"][1]
            assert e.lidar["beams"] in realism["beams"]


@pytest.mark.parametrize("key", ["kth_runs", "kth_clean_runs"])
@pytest.mark.parametrize("value", [-1, 1.5])
def test_a_bad_run_count_is_named(key, value):
    with pytest.raises(ConfigError, match=rf"splits\.train\.{key}="):
        _plan(**{key: value})


def test_the_sim9c_config_plans_the_88_noisy_episodes_of_the_model_card():
    plan = plan_episodes(load_config("generate_sim9c", []))
    kinds = Counter((e.building.split, e.building.kind) for e in plan)
    assert kinds == {("train", "procedural"): 60, ("train", "kth"): 4, ("train", "kth_tile"): 14,
                     ("val", "procedural"): 9, ("val", "kth"): 1}
    assert all(e.lidar and e.slam for e in plan)  # no clean-LiDAR runs, SLAM error on every one
    assert {e.building.building_id for e in plan if e.building.kind == "kth" and e.building.split == "val"} == {"kth_50037764_PLAN1"}


def _plan_of(config: str) -> list:
    return plan_episodes(load_config(config, []))


def _buildings(plan: list) -> set[str]:
    return {e.building.building_id for e in plan}


def test_the_wider_configs_add_buildings_that_no_other_set_draws():
    wide, wider = _plan_of("generate_simwide"), _plan_of("generate_simwider")
    assert Counter(e.building.split for e in wide) == {"train": 180} and Counter(e.building.split for e in wider) == {"train": 360}
    assert all(e.building.kind == "procedural" and e.lidar and e.slam for e in wide + wider)
    sim9c, simwide, simwider = _buildings(_plan_of("generate_sim9c")), _buildings(wide), _buildings(wider)
    assert (len(simwide), len(simwider)) == (180, 360)  # one run per building
    assert not (sim9c & simwide or sim9c & simwider or simwide & simwider)


def test_the_wide_clean_config_runs_the_wide_buildings_on_the_simulators_own_lidar():
    clean = _plan_of("generate_simwideclean")
    assert _buildings(clean) == _buildings(_plan_of("generate_simwide"))
    assert len(clean) == 180 and not any(e.lidar or e.slam for e in clean)
