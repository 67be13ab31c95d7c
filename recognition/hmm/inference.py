"""Log-space HMM inference kernels over padded batches (Rabiner 1989, §III).

All functions take per-frame emission log-likelihoods ``log_b`` (..., T, K), log start
probabilities ``log_pi`` (..., K), log transitions ``log_A`` (..., K, K) and ``lengths`` whose
shape is that of ``log_b`` without its last two axes (or broadcastable to it). Leading axes are
free: (B,) for one model over a batch, (C, B) for C stacked models scoring the same batch.

Frames ``t >= lengths`` are padding. The forward variable is carried unchanged through padding,
so ``log_alpha[..., -1, :]`` is the last *valid* frame's, and ``log_beta`` is 0 from the last
valid frame on; posteriors are 0 on padding and Viterbi paths are -1 there.

The sums over predecessor states are computed as ``m + log(exp(x - m) @ A)`` with ``m`` the
per-row maximum: exact in log space except that terms more than ~700 nats below the best
state of that frame are dropped (the same precision as Rabiner's scaling, §V-A), and 3-4x
faster on CPU than a (K x K) logsumexp per frame.
"""

from __future__ import annotations

import torch
from torch import Tensor

from cye.recognition.hmm.batch import mask_from_lengths

__all__ = ["backward", "forward", "log_likelihood", "posteriors", "transition_counts", "viterbi"]


def _logmatmul(x: Tensor, A: Tensor) -> Tensor:
    """``log(exp(x) @ A)`` for log-vectors x (..., K) and a probability matrix A (..., K, K)."""
    m = x.amax(-1, keepdim=True).clamp_min(torch.finfo(x.dtype).min)  # all -inf: -inf, not NaN
    return torch.log(torch.matmul(torch.exp(x - m).unsqueeze(-2), A).squeeze(-2)) + m


def _valid(log_b: Tensor, lengths: Tensor) -> Tensor:
    T = log_b.shape[-2]
    return mask_from_lengths(lengths, T).expand(log_b.shape[:-1])


def forward(log_b: Tensor, log_pi: Tensor, log_A: Tensor, lengths: Tensor) -> Tensor:
    """Forward variables ``log alpha_t(j)`` (..., T, K): Rabiner eqs. 19-20, in log space."""
    T = log_b.shape[-2]
    valid = _valid(log_b, lengths).unsqueeze(-1)
    A = torch.exp(log_A)
    alpha = torch.empty_like(log_b)
    a = log_pi + log_b[..., 0, :]
    alpha[..., 0, :] = a
    for t in range(1, T):
        nxt = _logmatmul(a, A) + log_b[..., t, :]
        a = torch.where(valid[..., t, :], nxt, a)
        alpha[..., t, :] = a
    return alpha


def backward(log_b: Tensor, log_A: Tensor, lengths: Tensor) -> Tensor:
    """Backward variables ``log beta_t(i)`` (..., T, K): Rabiner eqs. 23-24, in log space."""
    T = log_b.shape[-2]
    valid = _valid(log_b, lengths).unsqueeze(-1)
    At = torch.exp(log_A).transpose(-1, -2)
    beta = torch.empty_like(log_b)
    b = torch.zeros_like(log_b[..., 0, :])
    beta[..., T - 1, :] = b
    zero = torch.zeros((), dtype=log_b.dtype, device=log_b.device)
    for t in range(T - 2, -1, -1):
        nxt = _logmatmul(log_b[..., t + 1, :] + b, At)
        b = torch.where(valid[..., t + 1, :], nxt, zero)
        beta[..., t, :] = b
    return beta


def log_likelihood(log_alpha: Tensor) -> Tensor:
    """``log P(O | lambda) = log sum_i alpha_T(i)`` (Rabiner eq. 21), shape (...)."""
    return torch.logsumexp(log_alpha[..., -1, :], dim=-1)


def posteriors(
    log_alpha: Tensor, log_beta: Tensor, lengths: Tensor, loglik: Tensor | None = None
) -> Tensor:
    """State posteriors ``gamma_t(i) = alpha_t(i) beta_t(i) / P(O|lambda)`` (Rabiner eq. 27).

    Returns probabilities (..., T, K), exactly 0 on padded frames.
    """
    if loglik is None:
        loglik = log_likelihood(log_alpha)
    g = torch.exp(log_alpha + log_beta - loglik[..., None, None])
    valid = _valid(log_alpha, lengths).unsqueeze(-1)
    return torch.where(valid, g, torch.zeros((), dtype=g.dtype, device=g.device))


def transition_counts(
    log_alpha: Tensor,
    log_beta: Tensor,
    log_b: Tensor,
    log_A: Tensor,
    lengths: Tensor,
    loglik: Tensor | None = None,
    chunk: int = 64,
) -> Tensor:
    """Expected transition counts ``sum_t xi_t(i, j)`` (..., K, K): Rabiner eqs. 36-37.

    ``xi_t(i,j) = alpha_t(i) a_ij b_j(O_t+1) beta_t+1(j) / P(O|lambda)``, summed over the valid
    transitions t = 0 .. lengths - 2, computed ``chunk`` frames at a time to bound memory.
    """
    if loglik is None:
        loglik = log_likelihood(log_alpha)
    T = log_alpha.shape[-2]
    K = log_alpha.shape[-1]
    valid = _valid(log_alpha, lengths)
    out = torch.zeros(*log_alpha.shape[:-2], K, K, dtype=log_alpha.dtype, device=log_alpha.device)
    nxt = log_b + log_beta
    for s in range(0, T - 1, chunk):
        e = min(s + chunk, T - 1)
        la = log_alpha[..., s:e, :].unsqueeze(-1) - loglik[..., None, None, None]
        lb = nxt[..., s + 1 : e + 1, :].unsqueeze(-2)
        lx = la + log_A.unsqueeze(-3) + lb
        w = valid[..., s + 1 : e + 1, None, None]
        zero = torch.zeros((), dtype=lx.dtype, device=lx.device)
        out = out + torch.where(w, torch.exp(lx), zero).sum(-3)
    return out


def viterbi(
    log_b: Tensor, log_pi: Tensor, log_A: Tensor, lengths: Tensor
) -> tuple[Tensor, Tensor]:
    """Most likely state paths (..., T) (long, -1 on padding) and their log-probabilities (...).

    Rabiner eqs. 32-35: ``delta_t(j) = max_i [delta_t-1(i) a_ij] b_j(O_t)`` with back-pointers
    ``psi_t(j)``, then backtracking ``q*_t = psi_t+1(q*_t+1)``.
    """
    T, K = log_b.shape[-2], log_b.shape[-1]
    valid = _valid(log_b, lengths)
    stay = torch.arange(K, device=log_b.device).expand(log_b.shape[:-2] + (K,))
    psi = torch.empty(log_b.shape, dtype=torch.long, device=log_b.device)
    psi[..., 0, :] = stay
    delta = log_pi + log_b[..., 0, :]
    for t in range(1, T):
        best, arg = (delta.unsqueeze(-1) + log_A).max(dim=-2)
        v = valid[..., t, None]
        delta = torch.where(v, best + log_b[..., t, :], delta)
        psi[..., t, :] = torch.where(v, arg, stay)
    score, last = delta.max(dim=-1)
    path = torch.empty(log_b.shape[:-1], dtype=torch.long, device=log_b.device)
    path[..., T - 1] = last
    for t in range(T - 1, 0, -1):
        path[..., t - 1] = psi[..., t, :].gather(-1, path[..., t : t + 1]).squeeze(-1)
    path = torch.where(valid, path, torch.full_like(path, -1))
    return path, score
