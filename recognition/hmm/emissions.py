"""Emission densities ``b_j(o)`` of continuous-density HMMs: Gaussians and Gaussian mixtures.

One class does the work, `GaussianMixtureEmission` (Rabiner 1989 eq. 49:
``b_j(o) = sum_m c_jm N(o; mu_jm, U_jm)``), with diagonal or full covariances;
`GaussianEmission` is its single-component case. Parameters are torch buffers
(``weights`` (K, M), ``means`` (K, M, D), ``covars`` (K, M, D) for 'diag' or (K, M, D, D) for
'full'), so ``.to(device)`` and ``state_dict()`` work as for any torch module.

`log_prob` is batched over any leading axes, e.g. (B, T, D) -> (B, T, K), with an optional mask
of valid frames (masked entries are 0). Baum-Welch uses `init_stats` / `accumulate` / `m_step`
(Rabiner eqs. 52-54); statistics are accumulated about a fixed shift (the data mean) so that
variances do not suffer from cancellation far from the origin.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from cye.recognition.hmm.kmeans import kmeans

__all__ = ["COVARIANCE_TYPES", "Emission", "GaussianEmission", "GaussianMixtureEmission"]

COVARIANCE_TYPES = ("diag", "full")
_LOG2PI = math.log(2.0 * math.pi)
_CHUNK = 1 << 22  # elements of the largest (N, C, D) temporary


class Emission(nn.Module):
    """Base class: ``n_states`` state densities over ``n_features``-dimensional frames."""

    n_states: int
    n_features: int

    def log_prob(self, X: Tensor, mask: Tensor | None = None) -> Tensor:
        """``log b_j(x)`` (..., K) for frames X (..., D); 0 where ``mask`` is False."""
        if X.shape[-1] != self.n_features:
            raise ValueError(f"X has {X.shape[-1]} features, expected {self.n_features}")
        lead = X.shape[:-1]
        flat = X.reshape(-1, self.n_features)
        if mask is None:
            out = self._log_prob_flat(flat)
        else:
            m = mask.reshape(-1).bool()
            out = flat.new_zeros(flat.shape[0], self.n_states)
            out[m] = self._log_prob_flat(flat[m])
        return out.reshape(*lead, self.n_states)

    def _log_prob_flat(self, X: Tensor) -> Tensor:  # pragma: no cover - abstract
        raise NotImplementedError


def logsumexp_mix(comp: Tensor) -> Tensor:
    """``logsumexp`` over the (small) last axis, as elementwise ops over its slices: torch's
    CPU reductions over a short trailing axis are an order of magnitude slower."""
    M = comp.shape[-1]
    if M == 1:
        return comp[..., 0]
    m = comp[..., 0]
    for i in range(1, M):
        m = torch.maximum(m, comp[..., i])
    m = torch.where(torch.isfinite(m), m, torch.zeros_like(m))
    s = torch.exp(comp[..., 0] - m)
    for i in range(1, M):
        s = s + torch.exp(comp[..., i] - m)
    return torch.log(s) + m


def _floor_full(cov: Tensor, floor: Tensor) -> Tensor:
    """Smallest change making ``cov - diag(floor)`` positive semi-definite (eigenvalue clamp
    in the floor's whitened coordinates; the exact ML solution under the constraint)."""
    s = floor.sqrt()
    S = cov / (s.unsqueeze(-1) * s.unsqueeze(-2))
    S = 0.5 * (S + S.transpose(-1, -2))
    evals, evecs = torch.linalg.eigh(S)
    need = evals.amin(-1) < 1.0
    if not bool(need.any()):
        return cov
    fixed = (evecs * evals.clamp_min(1.0).unsqueeze(-2)) @ evecs.transpose(-1, -2)
    fixed = fixed * (s.unsqueeze(-1) * s.unsqueeze(-2))
    return torch.where(need[..., None, None], 0.5 * (fixed + fixed.transpose(-1, -2)), cov)


class GaussianMixtureEmission(Emission):
    """Per-state mixtures of ``n_mix`` Gaussians with 'diag' or 'full' covariances."""

    def __init__(
        self,
        n_states: int,
        n_features: int,
        n_mix: int = 1,
        covariance_type: str = "diag",
        *,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        if covariance_type not in COVARIANCE_TYPES:
            raise ValueError(
                f"covariance_type must be one of {COVARIANCE_TYPES}, got {covariance_type!r}"
            )
        for name, v in (("n_states", n_states), ("n_features", n_features), ("n_mix", n_mix)):
            if int(v) < 1:
                raise ValueError(f"{name} must be >= 1, got {v}")
        K, D, M = int(n_states), int(n_features), int(n_mix)
        self.n_states, self.n_features, self.n_mix = K, D, M
        self.covariance_type = covariance_type
        kw = {"dtype": dtype, "device": device}
        self.register_buffer("weights", torch.full((K, M), 1.0 / M, **kw))
        self.register_buffer("means", torch.zeros(K, M, D, **kw))
        if covariance_type == "diag":
            self.register_buffer("covars", torch.ones(K, M, D, **kw))
        else:
            self.register_buffer("covars", torch.eye(D, **kw).expand(K, M, D, D).clone())

    # ----------------------------------------------------------------- parameters
    @property
    def n_components(self) -> int:
        """Total number of Gaussians, ``n_states * n_mix``."""
        return self.n_states * self.n_mix

    def diag_covars(self) -> Tensor:
        """Per-Gaussian variances (K, M, D) (the diagonal of full covariances)."""
        if self.covariance_type == "diag":
            return self.covars
        return torch.diagonal(self.covars, dim1=-2, dim2=-1)

    def set_parameters(
        self,
        means: Tensor | None = None,
        covars: Tensor | None = None,
        weights: Tensor | None = None,
    ) -> None:
        """Set parameters (numpy or torch); for ``n_mix == 1`` the M axis may be omitted.

        Shapes: means (K, M, D), covars (K, M, D) diag / (K, M, D, D) full, weights (K, M).
        Raises ValueError on a wrong shape, non-finite values, non-positive variances or
        non-positive-definite covariances, or weights that do not sum to one.
        """
        K, M, D = self.n_states, self.n_mix, self.n_features
        kw = {"dtype": self.means.dtype, "device": self.means.device}
        if means is not None:
            m = torch.as_tensor(means).to(**kw)
            if M == 1 and tuple(m.shape) == (K, D):
                m = m.unsqueeze(1)
            if tuple(m.shape) != (K, M, D):
                raise ValueError(f"means must have shape {(K, M, D)}, got {tuple(m.shape)}")
            if not bool(torch.isfinite(m).all()):
                raise ValueError("means contain NaN or infinite values")
            self.means.copy_(m)
        if covars is not None:
            c = torch.as_tensor(covars).to(**kw)
            want = (K, M, D) if self.covariance_type == "diag" else (K, M, D, D)
            if M == 1 and tuple(c.shape) == (want[0],) + want[2:]:
                c = c.unsqueeze(1)
            if tuple(c.shape) != want:
                raise ValueError(f"covars must have shape {want}, got {tuple(c.shape)}")
            if not bool(torch.isfinite(c).all()):
                raise ValueError("covars contain NaN or infinite values")
            if self.covariance_type == "diag":
                if bool((c <= 0).any()):
                    raise ValueError("diagonal covariances must be positive")
            else:
                if not torch.allclose(c, c.transpose(-1, -2), rtol=1e-8, atol=1e-10):
                    raise ValueError("full covariances must be symmetric")
                if bool((torch.linalg.cholesky_ex(c).info != 0).any()):
                    raise ValueError("full covariances must be positive definite")
            self.covars.copy_(c)
        if weights is not None:
            w = torch.as_tensor(weights).to(**kw)
            if M == 1 and tuple(w.shape) == (K,):
                w = w.unsqueeze(1)
            if tuple(w.shape) != (K, M):
                raise ValueError(f"weights must have shape {(K, M)}, got {tuple(w.shape)}")
            if bool((w < 0).any()) or not torch.allclose(w.sum(-1), torch.ones_like(w[:, 0])):
                raise ValueError("mixture weights must be >= 0 and sum to 1 per state")
            self.weights.copy_(w)

    # ----------------------------------------------------------------- densities
    def component_log_prob(self, X: Tensor) -> Tensor:
        """``log N(x; mu_jm, U_jm)`` (N, K, M) for frames X (N, D), without mixture weights.

        (Computed in (N, M, K) memory order, so that ``out[..., m]`` slices are contiguous.)
        """
        K, M, D = self.n_states, self.n_mix, self.n_features
        C = K * M
        mu = self.means.transpose(0, 1).reshape(C, D)
        shift = mu.mean(0)
        Xc = X - shift
        mc = mu - shift
        if self.covariance_type == "diag":
            var = self.covars.transpose(0, 1).reshape(C, D)
            prec = 1.0 / var
            maha = (Xc * Xc) @ prec.T - 2.0 * Xc @ (mc * prec).T + (mc * mc * prec).sum(-1)
            maha = maha.clamp_min(0.0)
            logdet = torch.log(var).sum(-1)
        else:
            cov = self.covars.transpose(0, 1).reshape(C, D, D)
            L, info = torch.linalg.cholesky_ex(cov)
            if bool((info != 0).any()):
                raise ValueError("a full covariance matrix is not positive definite")
            eye = torch.eye(D, dtype=X.dtype, device=X.device).expand(C, D, D)
            W = torch.linalg.solve_triangular(L, eye, upper=False).transpose(-1, -2)  # L^-T
            Wf = W.permute(1, 0, 2).reshape(D, C * D)
            mW = (mc.unsqueeze(1) @ W).squeeze(1)  # (C, D)
            logdet = 2.0 * torch.log(torch.diagonal(L, dim1=-2, dim2=-1)).sum(-1)
            step = max(1, _CHUNK // (C * D))
            parts = [
                ((Xc[s : s + step] @ Wf).reshape(-1, C, D) - mW).square().sum(-1)
                for s in range(0, Xc.shape[0], step)
            ]
            maha = torch.cat(parts) if parts else Xc.new_zeros(0, C)
        out = -0.5 * (D * _LOG2PI + logdet + maha)
        return out.reshape(-1, M, K).permute(0, 2, 1)

    def weighted_component_log_prob(self, X: Tensor) -> Tensor:
        """``log c_jm + log N(x; mu_jm, U_jm)`` (N, K, M); logsumexp over M gives `log_prob`."""
        return self.component_log_prob(X) + torch.log(self.weights)

    def _log_prob_flat(self, X: Tensor) -> Tensor:
        return logsumexp_mix(self.weighted_component_log_prob(X))

    def component_posteriors(
        self, X: Tensor, gamma: Tensor, comp: Tensor | None = None
    ) -> Tensor:
        """``gamma_t(j, m)`` (N, K, M): state posteriors split over mixture components
        (Rabiner eq. 54's gamma_t(j, k)); ``comp`` may pass precomputed
        `weighted_component_log_prob`."""
        if self.n_mix == 1:
            return gamma.unsqueeze(-1)
        if comp is None:
            comp = self.weighted_component_log_prob(X)
        return gamma.unsqueeze(-1) * torch.exp(comp - logsumexp_mix(comp).unsqueeze(-1))

    # ----------------------------------------------------------------- Baum-Welch
    def init_stats(self, shift: Tensor | None = None) -> dict[str, Tensor]:
        """Zeroed sufficient statistics, accumulated about ``shift`` (D,)."""
        K, M, D = self.n_states, self.n_mix, self.n_features
        kw = {"dtype": self.means.dtype, "device": self.means.device}
        s2 = (K, M, D) if self.covariance_type == "diag" else (K, M, D, D)
        return {
            "shift": torch.zeros(D, **kw) if shift is None else shift.to(**kw),
            "occ": torch.zeros(K, M, **kw),
            "s1": torch.zeros(K, M, D, **kw),
            "s2": torch.zeros(*s2, **kw),
        }

    def accumulate(
        self, stats: dict[str, Tensor], X: Tensor, gamma: Tensor, comp: Tensor | None = None
    ) -> None:
        """Add frames X (N, D) with state posteriors gamma (N, K) to ``stats`` in place
        (``comp``: optional precomputed `weighted_component_log_prob` of X)."""
        K, M, D = self.n_states, self.n_mix, self.n_features
        r = self.component_posteriors(X, gamma, comp).reshape(-1, K * M)
        Xc = X - stats["shift"]
        stats["occ"] += r.sum(0).reshape(K, M)
        stats["s1"] += (r.T @ Xc).reshape(K, M, D)
        if self.covariance_type == "diag":
            stats["s2"] += (r.T @ (Xc * Xc)).reshape(K, M, D)
        else:
            step = max(1, _CHUNK // (K * M * D))
            for s in range(0, Xc.shape[0], step):
                x, w = Xc[s : s + step], r[s : s + step]
                stats["s2"] += torch.einsum("nc,nd,ne->cde", w, x, x).reshape(K, M, D, D)

    def m_step(
        self,
        stats: dict[str, Tensor],
        var_floor: Tensor,
        *,
        min_occupancy: float = 1e-6,
        weight_floor: float = 1e-4,
    ) -> None:
        """Re-estimate weights, means and covariances (Rabiner eqs. 52-54) from ``stats``.

        Variances are floored at ``var_floor`` (D,) (full covariances so that
        ``U - diag(var_floor)`` is positive semi-definite); Gaussians and states whose
        occupancy is below ``min_occupancy`` keep their parameters; mixture weights are floored
        at ``weight_floor`` and renormalised.
        """
        occ, s1, s2, shift = stats["occ"], stats["s1"], stats["s2"], stats["shift"]
        ok = occ > min_occupancy
        denom = occ.clamp_min(min_occupancy).unsqueeze(-1)
        mc = s1 / denom
        floor = var_floor.to(occ)
        if self.covariance_type == "diag":
            var = (s2 / denom - mc * mc).clamp_min(0.0)
            var = torch.maximum(var, floor)
            self.covars.copy_(torch.where(ok.unsqueeze(-1), var, self.covars))
        else:
            cov = s2 / denom.unsqueeze(-1) - mc.unsqueeze(-1) * mc.unsqueeze(-2)
            cov = _floor_full(cov, floor)
            self.covars.copy_(torch.where(ok[..., None, None], cov, self.covars))
        self.means.copy_(torch.where(ok.unsqueeze(-1), mc + shift, self.means))
        occ_state = occ.sum(-1, keepdim=True)
        if self.n_mix > 1:
            w = occ / occ_state.clamp_min(min_occupancy)
            w = w.clamp_min(weight_floor)
            w = w / w.sum(-1, keepdim=True)
            self.weights.copy_(torch.where(occ_state > min_occupancy, w, self.weights))

    # ----------------------------------------------------------------- initialisation
    def init_from_assignments(
        self,
        X: Tensor,
        states: Tensor,
        var_floor: Tensor,
        *,
        generator: torch.Generator | None = None,
    ) -> None:
        """Initialise from frames X (N, D) hard-assigned to ``states`` (N,) (e.g. a uniform
        segmentation). Mixtures are seeded by k-means inside each state; a state with no
        frames copies its nearest (by index) non-empty neighbour, a Gaussian with one frame
        gets its state's variance; every variance is floored."""
        K, M = self.n_states, self.n_mix
        floor = var_floor.to(X)
        gmean = X.mean(0)
        gvar = torch.maximum(X.var(0, unbiased=False) if X.shape[0] > 1 else floor, floor)
        means = self.means.clone()
        covs = self.covars.clone()
        weights = torch.full_like(self.weights, 1.0 / M)
        filled = []

        def cov_of(x: Tensor, fallback: Tensor) -> Tensor:
            n = x.shape[0]
            if n < 2:
                v = fallback
                return v if self.covariance_type == "diag" else torch.diag(v)
            xc = x - x.mean(0)
            if self.covariance_type == "diag":
                return torch.maximum((xc * xc).mean(0), floor)
            return _floor_full(xc.T @ xc / n, floor)

        for k in range(K):
            Xk = X[states == k]
            if Xk.shape[0] == 0:
                continue
            filled.append(k)
            svar = torch.maximum(Xk.var(0, unbiased=False), floor) if Xk.shape[0] > 1 else gvar
            if M == 1:
                means[k, 0] = Xk.mean(0)
                covs[k, 0] = cov_of(Xk, svar)
                continue
            centres, labels = kmeans(Xk, M, generator=generator)
            counts = torch.bincount(labels, minlength=M).to(X.dtype)
            for m in range(M):
                sel = Xk[labels == m]
                means[k, m] = centres[m]
                covs[k, m] = cov_of(sel, svar)
            w = (counts / counts.sum()).clamp_min(1e-3)
            weights[k] = w / w.sum()
        if not filled:
            means[:] = gmean
            covs[:] = gvar if self.covariance_type == "diag" else torch.diag(gvar)
        else:
            idx = torch.tensor(filled)
            for k in range(K):
                if k not in filled:
                    src = int(idx[(idx - k).abs().argmin()])
                    means[k], covs[k], weights[k] = means[src], covs[src], weights[src]
        self.means.copy_(means)
        self.covars.copy_(covs)
        self.weights.copy_(weights)

    # ----------------------------------------------------------------- serialisation
    def config(self) -> dict:
        """JSON-serialisable constructor arguments."""
        return {
            "type": type(self).__name__,
            "n_states": self.n_states,
            "n_features": self.n_features,
            "n_mix": self.n_mix,
            "covariance_type": self.covariance_type,
        }


class GaussianEmission(GaussianMixtureEmission):
    """One Gaussian per state (diagonal or full covariance): the ``n_mix = 1`` mixture."""

    def __init__(
        self,
        n_states: int,
        n_features: int,
        covariance_type: str = "diag",
        *,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__(n_states, n_features, 1, covariance_type, dtype=dtype, device=device)

    def config(self) -> dict:
        """JSON-serialisable constructor arguments."""
        cfg = super().config()
        del cfg["n_mix"]
        return cfg


def emission_from_config(
    cfg: dict, *, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
) -> GaussianMixtureEmission:
    """Rebuild an (untrained) emission from `GaussianMixtureEmission.config` output."""
    kind = cfg.get("type")
    if kind == "GaussianEmission":
        return GaussianEmission(
            int(cfg["n_states"]), int(cfg["n_features"]), str(cfg["covariance_type"]),
            dtype=dtype, device=device,
        )
    if kind == "GaussianMixtureEmission":
        return GaussianMixtureEmission(
            int(cfg["n_states"]), int(cfg["n_features"]), int(cfg["n_mix"]),
            str(cfg["covariance_type"]), dtype=dtype, device=device,
        )
    raise ValueError(f"unknown emission type {kind!r}")
