"""An instruction's words as a learned embedding, mean-pooled: nothing to download (no tokenizer, no language
model). The vocabulary is the training instructions' words, kept in the checkpoint's config; a word outside
it maps to one shared "unknown" vector, so a new phrasing degrades instead of failing."""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

import torch
from torch import nn

UNKNOWN = 0  # the embedding row every word outside the vocabulary shares


def words(text: str) -> list[str]:
    """Lower-case words, punctuation and digits dropped: 'Pick up the bowl.' -> ['pick', 'up', 'the', 'bowl']."""
    return re.findall(r"[a-z]+", text.lower())


def vocabulary(texts: Iterable[str]) -> list[str]:
    """Every word of the training instructions, sorted (so the same texts always give the same rows)."""
    return sorted({word for text in texts for word in words(text)})


class InstructionEncoder(nn.Module):
    """Instructions (B strings) -> (B, dim): the mean of their words' learned vectors."""

    def __init__(self, vocab: Sequence[str], dim: int) -> None:
        super().__init__()
        self.rows = {word: row for row, word in enumerate(vocab, start=1)}
        self.embed = nn.EmbeddingBag(len(vocab) + 1, dim, mode="mean")

    def forward(self, texts: Sequence[str]) -> torch.Tensor:
        ids = [[self.rows.get(word, UNKNOWN) for word in words(text)] or [UNKNOWN] for text in texts]
        device = self.embed.weight.device
        flat = torch.tensor([i for row in ids for i in row], dtype=torch.long, device=device)
        offsets = torch.tensor([0, *(len(row) for row in ids[:-1])], dtype=torch.long, device=device).cumsum(0)
        return self.embed(flat, offsets)
