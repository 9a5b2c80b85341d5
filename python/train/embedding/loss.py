"""Weighted soft-margin ranking loss over batch-all triplets, paper §IV.B eq. (1).

J(a, p, n) = ln(1 + exp(α (d(a, p) − d(a, n)))) with Euclidean d. Triplets:
  cross-domain, both ways: (x_ik, y_il, y_jm) and (y_ik, x_il, x_jm), all k, l, m, i ≠ j;
  intra-domain:            (x_ik, x_il, x_jm) and (y_ik, y_il, y_jm), k ≠ l, i ≠ j;
x = map descriptors, y = image descriptors, i/j = locations, k/l/m = augmentations.

Rotation negatives (issue 13): map crops x̃ of a location at another orientation are negatives
for every map anchor (image → map and map → map triplets), their own location's included: the
grid stores each place at several orientations, so the map branch must tell them apart. They
are never anchors or positives. Shift negatives (crops of the same tile 50–100 m away, same
orientation) join them the same way: the filter needs the descriptor to tell a place from the
next block.

Own-turn family (issue 13, ``turn_weight``): J(y_i, x_l, Dᵏ x_m) for l, m of y_i's own location
and k = 1, 2, 3, where Dᵏ x is the map descriptor of the same crop turned by k quarter turns
(train.embedding.quarter_turn). Among the batch-all negatives these are 3 of about 4N per anchor,
so their share of eq. 1 is too small to move what a turn leaves alone; this family weighs them
on their own.

Reduction: eq. (1) sums every triplet. ``triplet_mean`` divides that sum by the number of
triplets (the scale then does not depend on n, K or R; intra_weight 1 is eq. 1 exactly);
``family_mean`` (the skeleton's) is mean(cross) + intra_weight · mean(intra), which equals
eq. 1 only for K = 2 and intra_weight 0.5.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

REDUCTIONS = ("family_mean", "triplet_mean")


def pairwise_distances(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Euclidean distances (Na, Nb). The clamp keeps the gradient finite at d = 0 (an anchor
    against itself, masked out but still differentiated)."""
    squared = (a[:, None, :] - b[None, :, :]).pow(2).sum(-1)
    return squared.clamp_min(1e-12).sqrt()


def triplet_terms(anchor: torch.Tensor, other: torch.Tensor, positive: torch.Tensor,
                  negative: torch.Tensor, alpha: float) -> torch.Tensor:
    """J over every valid triplet (anchor a, positive p, negative n) taken from ``other``;
    ``positive``/``negative`` are (Na, No) masks of which ``other`` rows may play each role."""
    dist = pairwise_distances(anchor, other)
    margin = dist[:, :, None] - dist[:, None, :]
    valid = positive[:, :, None] & negative[:, None, :]
    return F.softplus(alpha * margin[valid])


def embedding_loss(map_desc: torch.Tensor, image_desc: torch.Tensor, location: torch.Tensor,
                   alpha: float, intra_weight: float, reduction: str = "family_mean",
                   negative_map_desc: torch.Tensor | None = None) -> torch.Tensor:
    """Eq. (1) (see module docstring). ``location`` (N,) labels each (map, image) row;
    ``negative_map_desc`` (R, D), optional: extra map negatives (rotated or shifted crops)."""
    if reduction not in REDUCTIONS:
        raise ValueError(f"loss.reduction must be one of {REDUCTIONS}, not {reduction!r}")
    x, y = map_desc.float(), image_desc.float()
    n = len(location)
    same = location[:, None] == location[None, :]
    different = ~same
    not_self = ~torch.eye(n, dtype=torch.bool, device=location.device)
    # Map "others" for the triplets whose negatives are maps: the batch's maps, then the
    # extra ones (negative for every anchor, never positive).
    maps, map_positive, map_negative = x, same, different
    if negative_map_desc is not None and len(negative_map_desc):
        extra = len(negative_map_desc)
        maps = torch.cat([x, negative_map_desc.float()])
        map_positive = torch.cat([same, same.new_zeros(n, extra)], dim=1)
        map_negative = torch.cat([different, different.new_ones(n, extra)], dim=1)
    cross = torch.cat([triplet_terms(x, y, same, different, alpha),
                       triplet_terms(y, maps, map_positive, map_negative, alpha)])
    intra = torch.cat([triplet_terms(x, maps, map_positive & _pad(not_self, maps), map_negative,
                                     alpha),
                       triplet_terms(y, y, same & not_self, different, alpha)])
    if reduction == "triplet_mean":
        return (cross.sum() + intra_weight * intra.sum()) / (cross.numel() + intra.numel())
    loss = cross.mean()
    if intra.numel():  # K = 1 has no intra-domain positives
        loss = loss + intra_weight * intra.mean()
    return loss


def own_turn_terms(map_desc: torch.Tensor, image_desc: torch.Tensor, turned_map_desc: torch.Tensor,
                   location: torch.Tensor, alpha: float) -> torch.Tensor:
    """J(y_i, x_l, Dᵏ x_m) over every image y_i, map x_l of its location and turned map Dᵏ x_m
    of its location (module docstring); ``turned_map_desc`` (T, N, D) holds Dᵏ x for T turns."""
    n = len(location)
    same = location[:, None] == location[None, :]
    turns = len(turned_map_desc)
    maps = torch.cat([map_desc.float(), turned_map_desc.float().flatten(0, 1)])
    positive = torch.cat([same, same.new_zeros(n, turns * n)], dim=1)
    negative = torch.cat([same.new_zeros(n, n), same.repeat(1, turns)], dim=1)
    return triplet_terms(image_desc.float(), maps, positive, negative, alpha)


def _pad(mask: torch.Tensor, others: torch.Tensor) -> torch.Tensor:
    """(N, N) mask widened with True columns to (N, len(others))."""
    extra = len(others) - mask.shape[1]
    return torch.cat([mask, mask.new_ones(mask.shape[0], extra)], dim=1) if extra else mask
