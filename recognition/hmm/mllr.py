"""MLLR adaptation of Gaussian means (Leggetter & Woodland 1995; HTK's HAdapt / HERest).

Each Gaussian's mean is replaced by an affine function of its speaker-independent (SI) mean,

    mu_hat = W xi,   xi = [1, mu^T]^T (HTK's extended mean vector),   W of shape (D, D+1),

with one W shared by all Gaussians of a regression class (one global class by default). W
maximises the likelihood of adaptation data given the state/mixture posteriors gamma_g(t)
(Rabiner 1989 eqs. 27 and 54, computed by forward-backward). With diagonal covariances the
maximisation separates into rows (Leggetter & Woodland eqs. 21-22): row i solves

    G_i w_i = k_i,   G_i = sum_g (occ_g / s2_gi) xi_g xi_g^T,
                     k_i = sum_g (sum_t gamma_g(t) o_ti / s2_gi) xi_g.

Models with full covariances use their diagonals here (HTK's exact full-covariance update is
iterative). ``kind`` picks the transform family: 'full' (all of W), 'diag' (a gain and an offset
per channel: the calibration differences of a new glove user) or 'bias' (offsets only). Few
adaptation frames make G_i singular (fewer Gaussians with data than D+1); a ridge, relative to
G_i's trace, pulls the solution towards the identity transform, so directions the data does
not see stay unadapted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

from cye.recognition.hmm import inference
from cye.recognition.hmm.batch import iter_batches, mask_from_lengths
from cye.recognition.hmm.emissions import logsumexp_mix
from cye.recognition.hmm.kmeans import kmeans
from cye.recognition.hmm.model import HMM

__all__ = [
    "MLLR_KINDS",
    "MLLRTransform",
    "accumulate_mean_stats",
    "apply_transform",
    "estimate_transform",
    "identity_transform",
    "regression_classes",
    "transform_means",
]

MLLR_KINDS = ("full", "diag", "bias")


@dataclass
class MLLRTransform:
    """Per-regression-class mean transforms ``W`` (R, D, D+1) and each Gaussian's class.

    ``classes`` has one (K, M) long tensor per model, indexing the first axis of ``W``.
    """

    W: Tensor
    classes: list[Tensor]


def identity_transform(D: int, *, dtype: torch.dtype = torch.float64,
                       device: torch.device | str | None = None) -> Tensor:
    """The (D, D+1) transform ``[0 | I]`` that leaves means unchanged."""
    W = torch.zeros(D, D + 1, dtype=dtype, device=device)
    W[:, 1:] = torch.eye(D, dtype=dtype, device=device)
    return W


def regression_classes(
    means: Sequence[Tensor], n_classes: int, *, generator: torch.Generator | None = None
) -> list[Tensor]:
    """Group all Gaussians (means (K, M, D) per model) into ``n_classes`` regression classes
    by k-means of their means (HTK's regression class tree clusters means likewise)."""
    flat = torch.cat([m.reshape(-1, m.shape[-1]) for m in means])
    if n_classes <= 1:
        labels = torch.zeros(flat.shape[0], dtype=torch.long, device=flat.device)
    else:
        _, labels = kmeans(flat, min(int(n_classes), flat.shape[0]), generator=generator)
    out, off = [], 0
    for m in means:
        n = m.shape[0] * m.shape[1]
        out.append(labels[off : off + n].reshape(m.shape[0], m.shape[1]))
        off += n
    return out


@torch.no_grad()
def accumulate_mean_stats(
    model: HMM, sequences: Sequence[Tensor]
) -> tuple[Tensor, Tensor]:
    """Occupancies ``sum_t gamma_g(t)`` (K, M) and first-order sums ``sum_t gamma_g(t) o_t``
    (K, M, D) of the model's Gaussians over ``sequences``, by forward-backward."""
    em = model.emission
    K, M, D = em.n_states, em.n_mix, em.n_features
    occ = torch.zeros(K, M, dtype=model.dtype, device=model.device)
    s1 = torch.zeros(K, M, D, dtype=model.dtype, device=model.device)
    if not sequences:
        return occ, s1
    for _, Xb, Lb in iter_batches(list(sequences), dtype=model.dtype, device=model.device):
        valid = mask_from_lengths(Lb, Xb.shape[1])
        Xf = Xb[valid]
        comp = em.weighted_component_log_prob(Xf)
        log_b = Xb.new_zeros(Xb.shape[0], Xb.shape[1], K)
        log_b[valid] = logsumexp_mix(comp)
        alpha = inference.forward(log_b, model.log_startprob, model.log_transmat, Lb)
        beta = inference.backward(log_b, model.log_transmat, Lb)
        gamma = inference.posteriors(alpha, beta, Lb)[valid]
        r = em.component_posteriors(Xf, gamma, comp)  # (N, K, M)
        occ += r.sum(0)
        s1 += torch.einsum("nkm,nd->kmd", r, Xf)
    return occ, s1


def estimate_transform(
    means: Tensor,
    variances: Tensor,
    occ: Tensor,
    s1: Tensor,
    *,
    kind: str = "full",
    ridge: float = 1e-2,
) -> Tensor:
    """The ML transform W (D, D+1) for Gaussians with SI means (G, D), variances (G, D),
    occupancies (G,) and first-order sums (G, D); see the module docstring."""
    if kind not in MLLR_KINDS:
        raise ValueError(f"MLLR kind must be one of {MLLR_KINDS}, got {kind!r}")
    G, D = means.shape
    W0 = identity_transform(D, dtype=means.dtype, device=means.device)
    keep = occ > 0
    if not bool(keep.any()):
        return W0
    mu, var, occ, s1 = means[keep], variances[keep], occ[keep], s1[keep]
    P = occ.unsqueeze(-1) / var  # (G, D)
    Q = s1 / var  # (G, D)
    if kind == "bias":
        b = (Q - P * mu).sum(0) / P.sum(0)
        W0[:, 0] = b
        return W0
    if kind == "diag":
        one = torch.ones_like(mu)
        xi = torch.stack([one, mu], -1)  # (G, D, 2): per row i, [1, mu_gi]
        Gm = torch.einsum("gi,gip,giq->ipq", P, xi, xi)
        k = torch.einsum("gi,gip->ip", Q, xi)
        w0 = torch.tensor([0.0, 1.0], dtype=mu.dtype, device=mu.device).expand(D, 2)
    else:
        xi = torch.cat([torch.ones_like(mu[:, :1]), mu], -1)  # (G, D+1)
        Gm = torch.einsum("gi,gp,gq->ipq", P, xi, xi)
        k = Q.T @ xi
        w0 = W0
    n = Gm.shape[-1]
    lam = ridge * torch.diagonal(Gm, dim1=-2, dim2=-1).mean(-1) + 1e-12
    eye = torch.eye(n, dtype=mu.dtype, device=mu.device)
    rhs = (k - (Gm @ w0.unsqueeze(-1)).squeeze(-1)).unsqueeze(-1)
    delta = torch.linalg.solve(Gm + lam[:, None, None] * eye, rhs).squeeze(-1)
    w = w0 + delta
    if kind == "diag":
        W0[:, 0] = w[:, 0]
        W0[:, 1:] = torch.diag(w[:, 1])
        return W0
    return w


def apply_transform(means: Tensor, W: Tensor) -> Tensor:
    """``W xi`` for means (..., D) and W (D, D+1)."""
    return means @ W[:, 1:].T + W[:, 0]


def transform_means(si_means: Tensor, W: Tensor, classes: Tensor) -> Tensor:
    """Adapted means (K, M, D): each Gaussian's SI mean through its class's ``W[classes]``."""
    Wg = W[classes]  # (K, M, D, D+1)
    return (Wg[..., 1:] @ si_means.unsqueeze(-1)).squeeze(-1) + Wg[..., 0]
