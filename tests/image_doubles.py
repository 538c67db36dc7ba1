"""The image suites' test double (a module of its own: its factory has the state double's name)."""

from __future__ import annotations

import torch

from inspo_bench.core.features import Feature, ObsHistory
from inspo_bench.core.policy import PolicySpec
from inspo_bench.core.spec import SuiteSpec


class ImageToyPolicy:
    """A toy for the image suites: reads the agent position beside the frame and walks towards the table's
    centre, plus noise (touches the pixels only to prove they arrive as uint8 frames)."""

    name = "toy"
    nfe = 1
    digest = "toy-image-policy-v1"

    def __init__(self, suite: SuiteSpec) -> None:
        hz = suite.horizons
        self.spec = PolicySpec((Feature("image", "image", (96, 96, 3)), Feature("agent_pos", "state", (2,))),
                               hz.observe, hz.predict, 2)
        self.noise_shape = (hz.predict, 2)

    def encode(self, obs: ObsHistory) -> torch.Tensor:
        assert obs["image"].dtype == torch.uint8 and obs["image"].shape[-3:] == (96, 96, 3)
        return obs["agent_pos"][:, -1]

    def sample(self, cond: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        agent = cond.expand(len(noise), -1)
        steps = torch.linspace(1.0 / noise.shape[1], 1.0, noise.shape[1])[None, :, None]
        return agent[:, None] + steps * (torch.tensor([256.0, 256.0]) - agent)[:, None] * 0.5 + 10.0 * noise


def toy_policy(suite: SuiteSpec) -> ImageToyPolicy:
    """Named like doubles.toy_policy, so the table pairs the two runs as one method's State and Image rows."""
    return ImageToyPolicy(suite)
