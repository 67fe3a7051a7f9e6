"""The runner's blacklist: failed goals after a limit, unseen frontier parts at once."""

import numpy as np

from explorekit.engine.blacklist import Blacklist


def test_a_goal_is_blacklisted_on_its_limit_th_failure_and_blocks_its_neighbourhood():
    blacklist = Blacklist((50, 50), limit=2, radius_cells=3)
    blacklist.fail((10, 10))
    assert not blacklist.blocks((30, 30), (10, 10))
    blacklist.fail((10, 11))  # the same square of the failure count
    assert blacklist.count == 1
    assert blacklist.blocks((30, 30), (12, 12))
    assert not blacklist.blocks((30, 30), (14, 14))


def test_a_ban_blocks_frontiers_centred_on_the_unseen_part_wherever_they_snap():
    blacklist = Blacklist((50, 50), limit=3, radius_cells=1)
    unseen = np.array([[20, c] for c in range(5, 15)])
    blacklist.ban((23, 10), unseen)
    assert blacklist.count == 1
    assert blacklist.blocks((20, 6), (40, 40))  # a later chain through the same slot, snapped elsewhere
    assert blacklist.blocks((5, 5), (23, 10))
    assert not blacklist.blocks((20, 17), (40, 40))
