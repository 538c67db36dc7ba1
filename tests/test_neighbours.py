"""Pooled positives: each window's own chunk first, then the closest window of the closest other episodes."""

from __future__ import annotations

import torch

from inspo_bench.policies.neighbours import neighbour_windows


def test_each_window_pools_the_closest_window_of_each_nearest_other_episode() -> None:
    # three episodes along a line, each shifted a little: episode e at step t sits at t + 0.1 e
    episode = torch.tensor([0, 0, 0, 1, 1, 1, 2, 2, 2])
    history = (torch.tensor([0, 1, 2] * 3) + 0.1 * episode.float())[:, None]
    chosen = neighbour_windows(history, episode, 3)
    assert chosen[:, 0].tolist() == list(range(9))
    assert chosen[1, 1:].tolist() == [4, 7]  # step 1 of episode 1, then of episode 2 (farther)
    assert chosen[8, 1:].tolist() == [5, 2]  # from the far end: episode 1 is closer than episode 0
    assert (episode[chosen[:, 1:]] != episode[:, None]).all()


def test_more_positives_than_other_episodes_repeat_the_window_itself() -> None:
    episode = torch.tensor([0, 0, 1, 1])
    chosen = neighbour_windows(torch.arange(4.0)[:, None], episode, 4)
    assert chosen[0].tolist() == [0, 2, 0, 0]
    assert neighbour_windows(torch.arange(4.0)[:, None], episode, 1).tolist() == [[0], [1], [2], [3]]


def test_pooled_positives_come_from_demonstrations_of_the_same_instruction() -> None:
    from types import SimpleNamespace

    import numpy as np

    from inspo_bench.training.train import pooled_positives

    # four episodes through the same states (LIBERO's tasks all start at one arm pose), two instructions
    states = torch.zeros(8, 3)
    windows = SimpleNamespace(index=torch.arange(8)[:, None], episode=torch.tensor([0, 0, 1, 1, 2, 2, 3, 3]))
    texts = np.array(["left", "left", "right", "right", "left", "left", "right", "right"])
    chosen = pooled_positives(states, windows, 2, [texts])
    assert chosen is not None and (texts[chosen[:, 1].numpy()] == texts).all()
    assert (windows.episode[chosen[:, 1]] != windows.episode).all()
    assert pooled_positives(states, windows, 1, [texts]) is None
