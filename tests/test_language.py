"""Instruction features: words through a learned, mean-pooled embedding inside the policy's network."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from inspo_bench.core.errors import UserError
from inspo_bench.core.features import Feature
from inspo_bench.core.policy import PolicySpec
from inspo_bench.policies.drifting import DriftingPolicy
from inspo_bench.policies.language import UNKNOWN, InstructionEncoder, vocabulary, words
from inspo_bench.policies.normalize import MinMax

INSTRUCTIONS = ["pick up the black bowl next to the ramekin and place it on the plate",
                "pick up the black bowl on the ramekin and place it on the plate"]
SPEC = PolicySpec((Feature("state", "state", (3,)), Feature("instruction", "language")), 2, 8, 2)


def _policy() -> DriftingPolicy:
    config = {"action_dim": 2, "obs_dim": 3, "observe": 2, "down_dims": [16, 32], "step_embed_dim": 16,
              "language": {"features": ["instruction"], "vocab": vocabulary(INSTRUCTIONS), "dim": 8}}
    torch.manual_seed(0)
    norm = MinMax(torch.zeros(3), torch.ones(3))
    return DriftingPolicy.untrained(SPEC, config, norm, MinMax(-torch.ones(2), torch.ones(2)))


def test_words_and_vocabulary_ignore_case_punctuation_and_order() -> None:
    assert words("Pick up the bowl, then 2 plates.") == ["pick", "up", "the", "bowl", "then", "plates"]
    assert vocabulary(["b a", "a c"]) == ["a", "b", "c"] == vocabulary(["c a", "b"])


def test_an_instruction_is_the_mean_of_its_words_and_unknown_words_share_one_vector() -> None:
    encoder = InstructionEncoder(["bowl", "plate"], 4)
    table = encoder.embed.weight.detach()
    out = encoder(["the bowl", "plate", ""])
    assert out.shape == (3, 4)
    assert torch.allclose(out[0], (table[UNKNOWN] + table[1]) / 2) and torch.allclose(out[1], table[2])
    assert torch.allclose(out[2], table[UNKNOWN])  # no words at all: the unknown vector, not an error


def test_the_policy_is_conditioned_on_the_instruction_and_keeps_it_through_a_checkpoint(tmp_path: Path) -> None:
    policy = _policy()
    state = torch.rand(1, 2, 3)
    conds = [policy.encode({"state": state, "instruction": [text]}) for text in INSTRUCTIONS]
    assert conds[0].shape == (1, 2 * 3 + 8)
    assert torch.equal(conds[0][:, :6], conds[1][:, :6]) and not torch.equal(conds[0], conds[1])
    noise = torch.randn(1, 8, 2)
    chunks = [policy.sample(cond, noise) for cond in conds]
    assert not torch.allclose(chunks[0], chunks[1])
    policy.save(tmp_path / "p.pt")
    loaded = DriftingPolicy.load(tmp_path / "p.pt")  # weights_only: the vocabulary is plain config data
    again = loaded.sample(loaded.encode({"state": state, "instruction": [INSTRUCTIONS[0]]}), noise)
    assert torch.equal(again, chunks[0])


def test_a_network_without_an_instruction_encoder_refuses_a_language_spec() -> None:
    config = {"action_dim": 2, "obs_dim": 3, "observe": 2, "down_dims": [16, 32], "step_embed_dim": 16}
    norm = MinMax(torch.zeros(3), torch.ones(3))
    with pytest.raises(UserError, match="no language encoder for \\['instruction'\\]"):
        DriftingPolicy.untrained(SPEC, config, norm, MinMax(-torch.ones(2), torch.ones(2)))
