"""Positives pooled across demonstrations: the chunks other demonstrations gave in nearly the same state.

A demonstration dataset holds one chunk per observation, so a drift group conditioned on one observation
sees a single positive and is pulled to it whatever the noise: where the demonstrations choose between
ways (round an obstacle to the left or to the right) from the same state, the policy learns their
average and its noise no longer picks a way. Taking as positives the window itself and the nearest
window of each of the k - 1 nearest other episodes, in the normalized observation history, gives each
group the demonstrations' own spread of choices at that state.
"""

from __future__ import annotations

import torch

ROWS_PER_BLOCK = 1024  # bounds the (rows, N) distance block: 1024 x 40k floats is 160 MB


def neighbour_windows(history: torch.Tensor, episode: torch.Tensor, k: int) -> torch.Tensor:
    """history (N, D) normalized observation windows, episode (N,) -> (N, k) window indices: each window
    first, then the closest window of each of its k - 1 closest other episodes (fewer episodes: repeats)."""
    n, episodes = len(history), int(episode.max()) + 1
    others = min(k - 1, episodes - 1)
    chosen = torch.empty(n, k, dtype=torch.long)
    chosen[:, 0] = torch.arange(n)
    for lo in range(0, n if others else 0, ROWS_PER_BLOCK):
        rows = slice(lo, min(lo + ROWS_PER_BLOCK, n))
        dist = torch.cdist(history[rows], history)  # (r, N)
        dist[episode[rows][:, None] == episode[None, :]] = float("inf")
        columns = episode.expand_as(dist)  # each column's episode
        per_episode = torch.full((dist.shape[0], episodes), float("inf")).scatter_reduce(
            1, columns, dist, reduce="amin")  # (r, E) each episode's closest distance
        closest_in_episode = dist == per_episode.gather(1, columns)
        # one finite score per episode (its closest window), so the k - 1 smallest are k - 1 episodes
        score = torch.where(closest_in_episode, dist, torch.full_like(dist, float("inf")))
        chosen[rows, 1:1 + others] = score.topk(others, dim=1, largest=False).indices
    chosen[:, 1 + others:] = chosen[:, :1]
    return chosen
