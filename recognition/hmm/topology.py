"""HMM topologies: which transitions may be non-zero, and where a sequence may start.

A topology fixes the structural zeros of the transition matrix; Baum-Welch keeps them zero
(a zero ``a_ij`` gives a zero expected count xi_t(i, j), Rabiner 1989 eq. 37), so a left-right
model stays left-right however long it is trained.

- ``left-right`` (Bakis): ``a_ij = 0`` for ``j < i`` (Rabiner eq. 45) and for ``j > i + max_jump``
  (eq. 46, Delta = ``max_jump``); every sequence starts in the first state (eq. 47).
- ``ergodic``: every transition and every start state allowed.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

__all__ = ["TOPOLOGIES", "Topology", "ergodic", "left_right", "make_topology"]

TOPOLOGIES = ("left-right", "ergodic")
_ALIASES = {"left-right": "left-right", "leftright": "left-right", "left_right": "left-right",
            "bakis": "left-right", "ergodic": "ergodic", "full": "ergodic"}


@dataclass(frozen=True)
class Topology:
    """Structure of an HMM's transitions: ``kind`` in TOPOLOGIES, ``n_states``, ``max_jump``."""

    kind: str
    n_states: int
    max_jump: int = 1

    def __post_init__(self) -> None:
        if self.kind not in TOPOLOGIES:
            raise ValueError(f"topology must be one of {TOPOLOGIES}, got {self.kind!r}")
        if int(self.n_states) < 1:
            raise ValueError(f"n_states must be >= 1, got {self.n_states}")
        if int(self.max_jump) < 1:
            raise ValueError(f"max_jump must be >= 1, got {self.max_jump}")

    def transition_mask(self, device: torch.device | str | None = None) -> Tensor:
        """Boolean (K, K): True where ``a_ij`` may be non-zero."""
        K = self.n_states
        if self.kind == "ergodic":
            return torch.ones(K, K, dtype=torch.bool, device=device)
        i = torch.arange(K, device=device).unsqueeze(1)
        j = torch.arange(K, device=device).unsqueeze(0)
        return (j >= i) & (j <= i + self.max_jump)

    def start_mask(self, device: torch.device | str | None = None) -> Tensor:
        """Boolean (K,): True where ``pi_i`` may be non-zero."""
        if self.kind == "ergodic":
            return torch.ones(self.n_states, dtype=torch.bool, device=device)
        m = torch.zeros(self.n_states, dtype=torch.bool, device=device)
        m[0] = True
        return m

    def initial_startprob(
        self, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
    ) -> Tensor:
        """Uniform over the allowed start states."""
        m = self.start_mask(device).to(dtype)
        return m / m.sum()

    def initial_transmat(
        self,
        mean_duration: float | Tensor = 2.0,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> Tensor:
        """A transition matrix with expected state durations ``mean_duration`` (frames, >= 1).

        Self-loop ``a_ii = 1 - 1/d_i`` (a state's duration is geometric with mean
        ``1/(1 - a_ii)``, Rabiner §II); left-right models give the forward mass to the next
        state with 10 % of it spread over the longer jumps; ergodic models spread it evenly.
        """
        K = self.n_states
        d = torch.as_tensor(mean_duration, dtype=dtype, device=device).expand(K).clamp(min=1.0)
        stay = (1.0 - 1.0 / d).clamp(0.0, 0.99)
        if K == 1:
            return torch.ones(1, 1, dtype=dtype, device=device)
        mask = self.transition_mask(device)
        A = torch.zeros(K, K, dtype=dtype, device=device)
        if self.kind == "ergodic":
            A[:] = ((1.0 - stay) / (K - 1)).unsqueeze(1)
            A.diagonal().copy_(stay)
            return A
        for i in range(K):
            targets = [j for j in range(i + 1, K) if mask[i, j]]
            if not targets:
                A[i, i] = 1.0
                continue
            A[i, i] = stay[i]
            move = 1.0 - stay[i]
            if len(targets) == 1:
                A[i, targets[0]] = move
            else:
                A[i, targets[0]] = 0.9 * move
                for j in targets[1:]:
                    A[i, j] = 0.1 * move / (len(targets) - 1)
        return A

    def config(self) -> dict:
        """JSON-serialisable description (see `from_config`)."""
        return {"kind": self.kind, "n_states": int(self.n_states), "max_jump": int(self.max_jump)}

    @classmethod
    def from_config(cls, cfg: dict) -> Topology:
        """Inverse of `config`."""
        return cls(str(cfg["kind"]), int(cfg["n_states"]), int(cfg.get("max_jump", 1)))


def left_right(n_states: int, max_jump: int = 1) -> Topology:
    """Left-right (Bakis) topology: stay, or move forward by at most ``max_jump`` states."""
    return Topology("left-right", int(n_states), int(max_jump))


def ergodic(n_states: int) -> Topology:
    """Fully connected topology."""
    return Topology("ergodic", int(n_states), 1)


def make_topology(name: str | Topology, n_states: int, max_jump: int = 1) -> Topology:
    """Parse a topology name ('left-right' / 'bakis' / 'ergodic') or pass a Topology through."""
    if isinstance(name, Topology):
        if name.n_states != n_states:
            raise ValueError(f"topology has {name.n_states} states, model has {n_states}")
        return name
    kind = _ALIASES.get(str(name).lower().replace(" ", "-"))
    if kind is None:
        raise ValueError(f"topology must be one of {TOPOLOGIES}, got {name!r}")
    return Topology(kind, int(n_states), int(max_jump) if kind == "left-right" else 1)
