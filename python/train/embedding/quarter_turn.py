"""Map descriptors that turn with the map (issue 13): a quarter turn of the crop acts on its
descriptor by a fixed rotation D, so that the same place at another quarter turn can never look
like itself.

The grid stores every place at Θ orientations, and a street grid looks alike turned by 90° or
180°: a learnt descriptor that merely *may* tell them apart retrieved the half-turned map for a
third of the val images (models/README.md, v4–v8). Here the structure is built in. With R the
crop's turn by +90° of yaw (the renderer's crop at ψ + 90° is ``rot90(crop(ψ), -1)``) and h the
branch's unnormalised output, the descriptor is the projection onto C4's representations

    f(x) = ¼ Σₖ D⁻ᵏ h(Rᵏ x),  k = 0..3,   so that   f(R x) = D f(x).

D splits the D dimensions into three parts (``QuarterTurns``):
  * ``invariant`` dimensions, unchanged by a turn: what the place holds whatever its
    orientation (water, a park), so that a featureless crop keeps a stable descriptor;
  * ``sign`` dimensions, negated by a quarter turn and unchanged by a half turn;
  * the rest in pairs (a, b) → (−b, a): turned by 90° per quarter turn, negated by a half turn.
A half turn therefore moves a descriptor by twice its pairs' part, and the training loss can
take every map's three other quarter turns as negatives without rendering or describing them
(train.embedding.loss). Only the map branch carries it: the image branch learns to match.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

METADATA_KEY = "aerloc.quarter_turns"


def turn_crops(crops: torch.Tensor, quarter_turns: int) -> torch.Tensor:
    """(N, C, S, S) crops turned by ``quarter_turns`` × 90° of yaw (the renderer's convention:
    tests/python/train/embedding/test_quarter_turn.py): ``torch.rot90(crops, -k, (2, 3))``,
    written as transposes and flips, which export to ONNX (rot90 does not)."""
    k = quarter_turns % 4
    turned = crops.transpose(2, 3).flip(3) if k % 2 else crops
    return turned.flip((2, 3)) if k >= 2 else turned


@dataclass(frozen=True)
class QuarterTurns:
    """The split of a descriptor's ``dim`` dimensions: ``invariant`` first, then ``sign``, then
    pairs (the remainder, which must be even)."""

    dim: int
    invariant: int
    sign: int

    def __post_init__(self):
        pairs = self.dim - self.invariant - self.sign
        if self.invariant < 0 or self.sign < 0 or pairs < 0 or pairs % 2:
            raise ValueError(f"quarter_turns: invariant {self.invariant} + sign {self.sign} must "
                             f"leave an even number ≥ 0 of the {self.dim} dimensions for pairs")

    @classmethod
    def from_config(cls, config: dict | None, dim: int) -> "QuarterTurns | None":
        """``{invariant: I, sign: S}`` from a branch's ``quarter_turns`` key; None when absent."""
        if not config:
            return None
        return cls(dim, int(config["invariant"]), int(config["sign"]))

    def metadata(self) -> str:
        return f"invariant={self.invariant},sign={self.sign}"

    @classmethod
    def from_metadata(cls, value: str | None, dim: int) -> "QuarterTurns | None":
        """The ONNX metadata value of ``metadata()``; None for a model without it."""
        if value is None:
            return None
        fields = dict(part.split("=") for part in value.split(","))
        return cls(dim, int(fields["invariant"]), int(fields["sign"]))

    def act(self, desc: torch.Tensor, quarter_turns: int) -> torch.Tensor:
        """Dᵏ applied to descriptors (..., dim): the descriptor of the crop turned by k × 90°."""
        k = quarter_turns % 4
        start = self.invariant + self.sign
        invariant = desc[..., :self.invariant]
        sign = desc[..., self.invariant:start] * (-1.0) ** k
        a, b = desc[..., start::2], desc[..., start + 1::2]
        # (a, b) → (−b, a) per quarter turn: k = 0, 1, 2, 3 give (a, b), (−b, a), (−a, −b), (b, −a).
        a, b = ((a, b), (-b, a), (-a, -b), (b, -a))[k]
        pairs = torch.stack([a, b], dim=-1).flatten(-2)
        return torch.cat([invariant, sign, pairs], dim=-1)

    def project(self, turned: torch.Tensor) -> torch.Tensor:
        """(4, N, dim) outputs h(Rᵏ x), k = 0..3 → f(x) = ¼ Σₖ D⁻ᵏ h(Rᵏ x), (N, dim)."""
        return sum(self.act(turned[k], -k) for k in range(4)) / 4
