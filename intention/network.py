"""lambda_net: all program CDHMMs joined through the shared initial/garbage state s00 (Fig. 3),
flattened into arrays over every state and arc of every program.

State layout (global indices, 0-based programs)::

    0                      s00, the shared initial / garbage state
    then, per program p:   s_p0 (start), its emitting ON/OFF states in chain order, s_pe (end)

Arcs: s00 -> s00 and s00 -> s_p0 for every p, each with a = 1/(P+1) (Fig. 3); s_p0 -> first state
(a = 1); each emitting state k -> k (a_kk) and k -> k+1 (1 - a_kk), the last one into s_pe;
s_pe -> s00 (a = 1), so one program can follow another. Every emitting state k has its density b_k
(shared by its self-loop and the arc into it, see `cye.intention.program_model`); the arcs into
s00, s_p0 and s_pe take the dynamic garbage value psi_mn of Fig. 4 (Eq. 11–12).

Everything the decoder needs per observation is held here as flat numpy arrays, the emitting
states' density parameters pre-arranged so one observation costs one small matrix-vector product
and a few elementwise operations (see `cye.intention.decoder`): no Python loop over programs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from cye.types import Primitive

from .densities import LOG_2PI, PSI_SIGMAS, density_params
from .program_model import ON, ProgramModel

__all__ = [
    "KIND_END",
    "KIND_GARBAGE",
    "KIND_OFF",
    "KIND_ON",
    "KIND_START",
    "Network",
]

KIND_GARBAGE = 0
KIND_START = 1
KIND_ON = 2
KIND_OFF = 3
KIND_END = 4
_KIND_NAMES = {KIND_GARBAGE: "garbage", KIND_START: "start", KIND_ON: "on", KIND_OFF: "off",
               KIND_END: "end"}


class Network:
    """lambda_net (Fig. 3) over programs ``models[0..P-1]``; immutable, arrays read-only.

    Public per-state arrays (length K = n_states): `state_program` (-1 for s00), `state_kind`
    (KIND_*), `state_action` (-1 where none), `state_rank` (position in its program's chain:
    start 0, emitting 1..n, end n+1; 0 for s00), `log_self` and `log_in` (log a of the self-loop and
    of the arc from the previous state; -inf where there is none). Per program: `start_index`,
    `end_index`, `first_index`. Per emitting state (length E, chain order): `emit_index` (its
    global index), `mean`, `cov` (regularised), `mu_theta`, `sigma2_theta` (floored), `log_psi`.
    """

    def __init__(self, models: Sequence[ProgramModel]) -> None:
        self.models: tuple[ProgramModel, ...] = tuple(models)
        if not self.models:
            raise ValueError("lambda_net needs at least one program model")
        for i, m in enumerate(self.models):
            if not isinstance(m, ProgramModel):
                raise TypeError(f"models[{i}] is not a ProgramModel")
        P = len(self.models)
        self.log_a00 = -math.log(P + 1.0)  # Fig. 3: a_{s00,*} = 1/(P+1)

        cols: tuple[list, ...] = ([], [], [], [], [], [])  # program, kind, action, rank, self, in

        def add(p: int, kind: int, action: int, rank: int, ls: float, li: float) -> int:
            for col, v in zip(cols, (p, kind, action, rank, ls, li), strict=True):
                col.append(v)
            return len(cols[0]) - 1

        add(-1, KIND_GARBAGE, -1, 0, -np.inf, -np.inf)  # s00 (its arcs are handled apart)
        start, end, first = [], [], []
        emit: list[int] = []
        raw: tuple[list, ...] = ([], [], [], [], [])  # mean, cov, resultant, floors
        for p, m in enumerate(self.models):
            start.append(add(p, KIND_START, -1, 0, -np.inf, self.log_a00))
            first.append(start[-1] + 1)
            prev_exit = 0.0  # s_p0 -> first state: a = 1
            for j, (st, aii) in enumerate(zip(m.states, m.self_loops(), strict=True)):
                kind = KIND_ON if st.phase == ON else KIND_OFF
                emit.append(add(p, kind, st.action, j + 1, math.log(aii), prev_exit))
                prev_exit = math.log(1.0 - aii)
                for col, v in zip(raw, (st.stats.mean, st.stats.cov, st.stats.resultant,
                                        m.pos_floor, m.sigma_theta_floor), strict=True):
                    col.append(v)
            end.append(add(p, KIND_END, -1, m.n_states + 1, -np.inf, prev_exit))
        # densities of all emitting states at once (Eq. 2–7 with the floors), as in
        # ProgramModel.densities()
        mean, cov, mu_t, s2_t = density_params(
            np.array(raw[0], dtype=float).reshape(-1, 2),
            np.array(raw[1], dtype=float).reshape(-1, 2, 2),
            np.array(raw[2], dtype=float).reshape(-1, 2),
            np.array(raw[3], dtype=float),
            np.array(raw[4], dtype=float),
        )
        prog, kind_, action, rank, log_self, log_in = cols

        def ro(a: np.ndarray) -> np.ndarray:
            a.setflags(write=False)
            return a

        self.state_program = ro(np.array(prog, dtype=np.int64))
        self.state_kind = ro(np.array(kind_, dtype=np.int8))
        self.state_action = ro(np.array(action, dtype=np.int64))
        self.state_rank = ro(np.array(rank, dtype=np.int64))
        self.log_self = ro(np.array(log_self, dtype=float))
        self.log_in = ro(np.array(log_in, dtype=float))
        self.start_index = ro(np.array(start, dtype=np.int64))
        self.end_index = ro(np.array(end, dtype=np.int64))
        self.first_index = ro(np.array(first, dtype=np.int64))
        self.emit_index = ro(np.array(emit, dtype=np.int64))
        self.mean = ro(mean)
        self.cov = ro(cov)
        self.mu_theta = ro(mu_t)
        self.sigma2_theta = ro(s2_t)
        det = self.cov[:, 0, 0] * self.cov[:, 1, 1] - self.cov[:, 0, 1] ** 2
        log_norm = -LOG_2PI - 0.5 * np.log(det)  # Eq. 4's normaliser
        self.log_psi = ro(log_norm - 0.5 * PSI_SIGMAS**2)  # Eq. 11
        self._build_kernel(log_norm, det)

    def _build_kernel(self, log_norm: np.ndarray, det: np.ndarray) -> None:
        """Arrange the emitting states' parameters for the decoder (density order: Eq. 9's first
        regime, then its second), so that log b of all of them is a gemv plus a few ufuncs."""
        s2 = self.sigma2_theta
        reg1 = np.flatnonzero(s2 <= np.pi)
        reg2 = np.flatnonzero(s2 > np.pi)
        order = np.concatenate([reg1, reg2])
        self._n_reg1 = len(reg1)
        self._dens_to_global = self.emit_index[order]
        # Quadratic form of Eq. 4 / Eq. 12 as q = F @ [x^2, xy, y^2, x, y, 1] in coordinates
        # centred on the network (less cancellation than raw room coordinates).
        self._origin = self.mean.mean(axis=0)
        mu = self.mean[order] - self._origin
        cov = self.cov[order]
        d = det[order]
        p00, p01, p11 = cov[:, 1, 1] / d, -cov[:, 0, 1] / d, cov[:, 0, 0] / d
        mx, my = mu[:, 0], mu[:, 1]
        F = np.empty((len(order), 6))
        F[:, 0] = p00
        F[:, 1] = 2.0 * p01
        F[:, 2] = p11
        F[:, 3] = -2.0 * (p00 * mx + p01 * my)
        F[:, 4] = -2.0 * (p01 * mx + p11 * my)
        F[:, 5] = p00 * mx * mx + 2.0 * p01 * mx * my + p11 * my * my
        self._F = F
        self._log_norm = log_norm[order].copy()
        self._log_psi = self.log_psi[order].copy()
        # Eq. 9, first regime: c1 - h1 * d^2 with d the wrapped difference.
        s2a = s2[reg1]
        self._mu1 = self.mu_theta[reg1].copy()
        self._h1 = 0.5 / s2a
        self._c1 = -0.5 * (LOG_2PI + np.log(s2a))
        # Eq. 9, second regime: (1 + 2 sum_p rho^{p^2} cos p d) / 2pi as a cubic in c = cos d
        # (Chebyshev: cos 2d = 2c^2 - 1, cos 3d = 4c^3 - 3c).
        rho = np.exp(-0.5 * s2[reg2])
        r1, r4, r9 = rho, rho**4, rho**9
        self._mu2 = self.mu_theta[reg2].copy()
        self._beta = np.stack(
            [1.0 - 2.0 * r4, 2.0 * r1 - 6.0 * r9, 4.0 * r4, 8.0 * r9], axis=1
        ) / (2.0 * math.pi)

    # -- description ----------------------------------------------------------------------------

    @property
    def n_programs(self) -> int:
        """P, the number of programs."""
        return len(self.models)

    @property
    def n_states(self) -> int:
        """K, the number of states of lambda_net (s00 included)."""
        return len(self.state_program)

    @property
    def n_emitting(self) -> int:
        """E, the number of states with a density b."""
        return len(self.emit_index)

    def primitives(self, program: int) -> tuple[Primitive, ...]:
        """The primitives of program `program`."""
        return self.models[program].primitives

    def program_states(self, program: int) -> np.ndarray:
        """Global indices of λ_program's states in chain order: s_p0, emitting..., s_pe."""
        return np.arange(self.start_index[program], self.end_index[program] + 1)

    def state_label(self, k: int) -> str:
        """A readable name: 's00', 'p1:start', 'p1:a2:on', 'p1:end' (0-based program, action)."""
        kind = int(self.state_kind[k])
        if kind == KIND_GARBAGE:
            return "s00"
        p = int(self.state_program[k])
        if kind in (KIND_ON, KIND_OFF):
            return f"p{p}:a{int(self.state_action[k])}:{_KIND_NAMES[kind]}"
        return f"p{p}:{_KIND_NAMES[kind]}"

    def replace_program(self, program: int, model: ProgramModel) -> Network:
        """A new network with program `program` replaced (e.g. after `ProgramModel.update`)."""
        models = list(self.models)
        models[program] = model
        return Network(models)

    def add_program(self, model: ProgramModel) -> Network:
        """A new network with `model` appended as program P."""
        return Network([*self.models, model])

    def __repr__(self) -> str:
        return f"Network(P={self.n_programs}, states={self.n_states}, emitting={self.n_emitting})"
