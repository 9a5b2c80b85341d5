"""Weighted soft-margin ranking loss over batch-all triplets, paper §IV.B eq. (1).

J(a, p, n) = ln(1 + exp(α (d(a, p) − d(a, n)))) with Euclidean d. Triplets:
  cross-domain, both ways: (x_ik, y_il, y_jm) and (y_ik, x_il, x_jm), all k, l, m, i ≠ j;
  intra-domain:            (x_ik, x_il, x_jm) and (y_ik, y_il, y_jm), k ≠ l, i ≠ j;
x = map descriptors, y = image descriptors, i/j = locations, k/l/m = augmentations.
Eq. (1) sums; we average each group over its valid triplets and weight the intra-domain group,
L = mean(cross) + intra_weight · mean(intra), so the loss scale does not depend on n and K.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F


def pairwise_distances(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Euclidean distances (Na, Nb). The clamp keeps the gradient finite at d = 0 (an anchor
    against itself, masked out but still differentiated)."""
    squared = (a[:, None, :] - b[None, :, :]).pow(2).sum(-1)
    return squared.clamp_min(1e-12).sqrt()


def triplet_terms(anchor: torch.Tensor, other: torch.Tensor, positive: torch.Tensor,
                  negative: torch.Tensor, alpha: float) -> torch.Tensor:
    """J over every valid triplet (anchor a, positive p, negative n) taken from ``other``;
    ``positive``/``negative`` are (N, N) masks of which ``other`` rows may play each role."""
    dist = pairwise_distances(anchor, other)
    margin = dist[:, :, None] - dist[:, None, :]
    valid = positive[:, :, None] & negative[:, None, :]
    return F.softplus(alpha * margin[valid])


def embedding_loss(map_desc: torch.Tensor, image_desc: torch.Tensor, location: torch.Tensor,
                   alpha: float, intra_weight: float) -> torch.Tensor:
    """Eq. (1) averaged per group (see module docstring). ``location`` (N,) labels each row."""
    x, y = map_desc.float(), image_desc.float()
    same = location[:, None] == location[None, :]
    different = ~same
    not_self = ~torch.eye(len(location), dtype=torch.bool, device=location.device)
    cross = torch.cat([triplet_terms(x, y, same, different, alpha),
                       triplet_terms(y, x, same, different, alpha)])
    intra = torch.cat([triplet_terms(x, x, same & not_self, different, alpha),
                       triplet_terms(y, y, same & not_self, different, alpha)])
    loss = cross.mean()
    if intra.numel():  # K = 1 has no intra-domain positives
        loss = loss + intra_weight * intra.mean()
    return loss
