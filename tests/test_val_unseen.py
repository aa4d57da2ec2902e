"""The shipped val_unseen split: 100+ episodes over 20+ unseen houses, R2R-like, with aliased episodes."""

from __future__ import annotations

import numpy as np

from talk2escape.navigation.episodes import load_default_episodes, load_episodes


def test_val_unseen_is_a_split_worth_reporting():
    eps = load_episodes("val_unseen")
    scenes = {e.scene_id for e in eps}
    assert len(eps) >= 100 and len(scenes) >= 20
    assert not scenes & {e.scene_id for e in load_default_episodes()}  # unseen: no house of the default set
    dist = np.array([e.geodesic_distance for e in eps])
    assert 3.0 <= dist.min() and dist.max() <= 20.0 and 7.0 <= dist.mean() <= 12.0  # R2R-like lengths
    aliased = [e for e in eps if e.info.get("aliased")]
    assert 0.1 <= len(aliased) / len(eps) <= 0.3
    assert len({str(e.episode_id) for e in eps}) == len(eps)
