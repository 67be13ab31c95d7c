"""Online token-passing Viterbi with dynamic garbage collection (§3.2.2, Fig. 4, Eq. 11–12),
in log space, vectorised over all states of lambda_net.

Per observation o_t (Fig. 4):

1. For every emitting state k: log b_k(o_t) (Eq. 1) and the Mahalanobis distance r_k(o_t)
   (Eq. 12, over (x, y)); psi* = psi of the state with the smallest r (Eq. 11).
2. Pass tokens: k -> k with a_kk b_k, (k - 1) -> k with a_{k-1,k} b_k; s00 -> s00 and s00 -> s_p0
   with a_{s00,*} (1/(P+1), Fig. 3) times psi*; the last state -> s_pe and s_pe -> s00 (a = 1)
   times psi*, so one program may follow another. Each state keeps its best incoming token
   (max, Viterbi).
3. Abandon arcs (not in the paper; ``log_abandon``, default `DEFAULT_LOG_ABANDON` = -30, None
   turns them off): every state k also passes its token to s00 with log a = log_abandon, i.e.
   the user may leave a program at any point, not only at its end. Without them the only way
   out of a program is through its end state, so after a program has been followed for a while
   the all-garbage path is hundreds of nats behind and garbage wins back only after tens of
   frames. With them the garbage token is never more than |log_abandon| (plus one frame's
   evidence) behind the best one. On the simulator's §4.2 test 2 (bench/intention.py), frames
   until garbage after leaving lambda_2: 36 with the paper's chain, 11 with our sub-states,
   6 with sub-states and abandon arcs (e^-20: 5, e^-10: 4), at a cost of 99.1 -> 98.1 % frames
   correct on the training executions (e^-20: 97.4 %, e^-10: 96.9 %). The arcs' weight
   e^-30 ~ 1e-13 is left out of the other arcs' normalisation.
4. Normalise so that the tokens sum to 1 (log-sum-exp), then floor each log token at `log_floor`
   (the paper's "underflow -> epsilon"): no token is ever -inf or NaN, and a state whose token
   has dropped to the floor can recover when observations fit it again.
5. q_t = argmax (ties go to the lower index, so s00 wins a tie with any s_p0).

Why the floor stays at log(1e-300) (`DEFAULT_LOG_FLOOR`): a floored token is a token that any
state holds for free, so a higher floor lets states deep inside a program win without their
program having been followed from its start (it breaks the left-right chain); and a garbage
token pinned at the floor gains nothing while a program still explains the frame better than
psi* by more than log(P+1), so it does not make garbage win back much sooner either. On the
§4.2 set (bench/intention.py, floor sweep, 11 random env trajectories) floors of 1e-50 / 1e-20 /
1e-10 took the random trajectories from 93.1 % garbage to 92.7 / 82.4 / 66.0 % and left the
win-back after lambda_2 at 5 frames (abandon arcs e^-20 on); without abandon arcs a 1e-20 floor
does shorten it (11 -> 6 frames) but then only 79.8 % of random-trajectory frames are garbage.

Tokens start as 1 in s00 and epsilon elsewhere. Bad observations (NaN/inf, |x| or |y| above
`MAX_COORD`, theta outside (-pi, pi] unless `wrap_angles`) raise ValueError and leave the decoder
state unchanged.

Garbage side: s00 and the start states s_p0 carry only the dynamic garbage density (a start
state's token is a delayed copy of s00's), so an estimate in them has program None and they count
towards `garbage_score`; the end state s_pe is reached from program p's last state, so it counts
for p (with nothing left to suggest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cye.types import Pose, Primitive

from .densities import MAX_COORD
from .network import KIND_END, KIND_GARBAGE, KIND_OFF, KIND_ON, KIND_START, Network

__all__ = [
    "DEFAULT_LOG_ABANDON",
    "DEFAULT_LOG_FLOOR",
    "IntentionDecoder",
    "IntentionEstimate",
    "Suggestion",
]

#: Floor on normalised log tokens: log(1e-300), just above float64's underflow (Fig. 4's epsilon).
DEFAULT_LOG_FLOOR = math.log(1e-300)
#: log a of the abandon arcs k -> s00 (module doc, step 3).
DEFAULT_LOG_ABANDON = -30.0

_PHASE = {KIND_GARBAGE: "garbage", KIND_START: "start", KIND_ON: "on", KIND_OFF: "off",
          KIND_END: "end"}
_TWO_PI = 2.0 * math.pi
_EXP_CLIP = -700.0


@dataclass(frozen=True, slots=True)
class Suggestion:
    """What the user is most likely doing: `program` and its primitives from `next_action` on.

    `next_action` is the current action while it is ON, the following one while OFF (the action
    is done), n_actions at the end state; `remaining` = primitives[next_action:]; `score` is the
    program's aggregated token score.
    """

    program: int
    name: str
    next_action: int
    remaining: tuple[Primitive, ...]
    score: float


@dataclass(frozen=True, slots=True)
class IntentionEstimate:
    """The decoder's answer after observation `t` (0-based count of observations so far - 1).

    * `state`: q_t, global index of the most likely state; `program`: its program, or None on the
      garbage side (s00, start states); `action`: its action index (None for s00/start/end);
      `phase`: "garbage", "start", "on", "off" or "end".
    * `log_scores`, `state_scores`: normalised log tokens and tokens over all K states (read-only;
      tokens sum to 1 up to the epsilon floor).
    * `program_scores`: (P,) tokens summed over each program's emitting and end states;
      `garbage_score`: s00 plus all start states. Together they sum to ~1.
    * `suggestion`: the program of q_t with its remaining primitives, or None for garbage.
    """

    t: int
    state: int
    program: int | None
    action: int | None
    phase: str
    log_scores: np.ndarray
    state_scores: np.ndarray
    program_scores: np.ndarray
    garbage_score: float
    suggestion: Suggestion | None

    @property
    def is_garbage(self) -> bool:
        """True when no program explains the observations best (program is None)."""
        return self.program is None


class IntentionDecoder:
    """Online recogniser over a `Network`: call `update(pose)` once per observation (Fig. 4)."""

    def __init__(
        self,
        network: Network,
        *,
        log_floor: float = DEFAULT_LOG_FLOOR,
        log_abandon: float | None = DEFAULT_LOG_ABANDON,
        wrap_angles: bool = False,
    ) -> None:
        if not isinstance(network, Network):
            raise TypeError("network must be a cye.intention.Network")
        if not (math.isfinite(log_floor) and log_floor < -math.log(network.n_states)):
            raise ValueError("log_floor must be finite and below log(1/K)")
        if log_abandon is not None and not (math.isfinite(log_abandon) and log_abandon < 0):
            raise ValueError("log_abandon must be None or a finite log-probability < 0")
        self.network = network
        self.log_floor = float(log_floor)
        self.log_abandon = None if log_abandon is None else float(log_abandon)
        self.wrap_angles = bool(wrap_angles)
        net = network
        self._starts = np.asarray(net.start_index)  # also where each program's block begins
        self._ends = np.asarray(net.end_index)
        self._log_self = np.asarray(net.log_self)
        # arc (k - 1) -> k for k >= 1; s_p0's predecessor is s00, not k - 1: filled in apart
        self._log_in_shift = np.asarray(net.log_in)[1:].copy()
        self._kind = np.asarray(net.state_kind)
        self._program = np.asarray(net.state_program)
        self._action = np.asarray(net.state_action)
        K = net.n_states
        self._v = np.empty(6)
        self._emis = np.empty(K)
        self._d = np.empty(K)
        self._d2 = np.empty(K)
        self._inn = np.empty(K)
        self.reset()

    def reset(self) -> None:
        """Initial tokens: 1 in s00, epsilon everywhere else (Fig. 4, Initialization)."""
        tok = np.full(self.network.n_states, self.log_floor)
        tok[0] = 0.0
        self._tok = tok
        self._tok_max = 0.0
        self._t = -1

    @property
    def t(self) -> int:
        """Index of the last observation processed (-1 before the first)."""
        return self._t

    @property
    def log_tokens(self) -> np.ndarray:
        """A copy of the current normalised log tokens (K,)."""
        return self._tok.copy()

    def _observation(self, pose: Pose | ArrayLike) -> tuple[float, float, float]:
        if isinstance(pose, Pose):
            x, y, th = pose.x, pose.y, pose.theta
        else:
            try:
                arr = np.asarray(pose, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"a pose must be a Pose or (x, y, theta), got {pose!r}") from None
            if arr.shape != (3,):
                raise ValueError(f"a pose must have shape (3,) = (x, y, theta), got {arr.shape}")
            x, y, th = (float(v) for v in arr)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
            raise ValueError(f"pose contains NaN or inf: ({x}, {y}, {th})")
        if abs(x) > MAX_COORD or abs(y) > MAX_COORD:
            raise ValueError(f"pose |x|, |y| must be <= {MAX_COORD:g} m: ({x}, {y})")
        if not (-math.pi < th <= math.pi):
            if not self.wrap_angles:
                raise ValueError(
                    f"pose theta must lie in (-pi, pi], got {th!r} (wrap it, e.g. with "
                    "cye.types.wrap_angle, or construct the decoder with wrap_angles=True)"
                )
            th = math.atan2(math.sin(th), math.cos(th))
            if th <= -math.pi:
                th = math.pi
        return x, y, th

    def log_densities(self, pose: Pose | ArrayLike) -> tuple[np.ndarray, float]:
        """(emis, log psi*) for one observation: emis (K,) is log b_k(o_t) for emitting states
        (Eq. 1) and log psi* (Eq. 11 of the state nearest by Eq. 12) elsewhere."""
        x, y, th = self._observation(pose)
        emis, log_psi = self._emissions(x, y, th)
        return emis.copy(), log_psi

    def _emissions(self, x: float, y: float, th: float) -> tuple[np.ndarray, float]:
        """log b_k(o_t) over all K states (Eq. 1, 4, 9) and log psi* (Eq. 11 at min r, Eq. 12),
        the non-emitting entries set to log psi*. In place on preallocated buffers: the returned
        array is overwritten by the next call."""
        net = self.network
        ox, oy = x - net._origin[0], y - net._origin[1]
        v = self._v
        v[0], v[1], v[2], v[3], v[4], v[5] = ox * ox, ox * oy, oy * oy, ox, oy, 1.0
        emis = np.dot(v, net._G, out=self._emis)  # -r^2 / 2 (Eq. 4 exponent, Eq. 12)
        log_psi = float(net._log_psi_all[int(np.argmax(emis))])  # Eq. 11 at min r (Eq. 12)
        emis += net._const  # Eq. 4 normaliser + Eq. 9 first-regime constant
        d, d2 = self._d, self._d2  # Eq. 9, sigma^2 <= pi: c1 - h1 * wrapped(theta - mu)^2
        np.subtract(th, net._mu1, out=d)
        np.abs(d, out=d)
        np.subtract(_TWO_PI, d, out=d2)
        np.minimum(d, d2, out=d)
        d *= d
        d *= net._h1
        emis -= d
        if len(net._reg2):  # Eq. 9, sigma^2 > pi: log of the Fourier series
            c = net._cos2 * math.cos(th)
            c += net._sin2 * math.sin(th)
            b = net._beta
            series = b[3] * c
            series += b[2]
            series *= c
            series += b[1]
            series *= c
            series += b[0]
            emis[net._reg2] += np.log(series)
        emis[net._non_emitting] = log_psi
        return emis, log_psi

    def update(self, pose: Pose | ArrayLike) -> IntentionEstimate:
        """Process one observation o_t = (x, y, theta) and return the estimate (Fig. 4).

        Raises ValueError (decoder state unchanged) for a bad pose, see the module doc.
        """
        x, y, th = self._observation(pose)
        emis, log_psi = self._emissions(x, y, th)
        tok = self._tok
        net = self.network
        new = tok + self._log_self  # recurring arcs k -> k
        inn = self._inn
        inn[0] = -np.inf
        np.add(tok[:-1], self._log_in_shift, out=inn[1:])  # (k - 1) -> k
        inn[self._starts] = tok[0] + net.log_a00  # s00 -> s_p0
        np.maximum(new, inn, out=new)
        new += emis
        # s00 <- s00, s00 <- s_pe (a = 1) and, with abandon arcs, s00 <- any state; times psi*
        g = max(tok[0] + net.log_a00_self, float(tok[self._ends].max()))
        if self.log_abandon is not None:
            g = max(g, self._tok_max + self.log_abandon)
        new[0] = g + log_psi
        m = float(new.max())
        p = new - m
        # keep exp() out of float64's subnormal range (slow on x86): terms below e^-700 are
        # negligible in the sum and are floored in log space below anyway
        np.maximum(p, _EXP_CLIP, out=p)
        np.exp(p, out=p)
        s = float(p.sum())
        lse = m + math.log(s)
        if not math.isfinite(lse):  # cannot happen for validated poses; never commit NaN
            raise FloatingPointError("non-finite token normalisation; decoder state unchanged")
        new -= lse
        p /= s
        np.maximum(new, self.log_floor, out=new)
        self._tok = new
        self._tok_max = m - lse
        self._t += 1
        return self._estimate(new, p)

    def _estimate(self, log_tok: np.ndarray, p: np.ndarray) -> IntentionEstimate:
        net = self.network
        k = int(np.argmax(log_tok))
        kind = int(self._kind[k])
        block = np.add.reduceat(p, self._starts)  # sums over [s_p0 .. s_pe]
        start_p = p[self._starts]
        program_scores = block - start_p
        garbage = float(p[0] + start_p.sum())
        program = None if kind in (KIND_GARBAGE, KIND_START) else int(self._program[k])
        action = int(self._action[k]) if kind in (KIND_ON, KIND_OFF) else None
        suggestion = None
        if program is not None:
            model = net.models[program]
            if kind == KIND_END:
                nxt = model.n_actions
            else:
                nxt = action if kind == KIND_ON else action + 1  # type: ignore[operator]
            suggestion = Suggestion(program, model.name, nxt, model.primitives[nxt:],
                                    float(program_scores[program]))
        log_tok = log_tok.view()
        log_tok.setflags(write=False)
        p.setflags(write=False)
        program_scores.setflags(write=False)
        return IntentionEstimate(
            t=self._t, state=k, program=program, action=action, phase=_PHASE[kind],
            log_scores=log_tok, state_scores=p, program_scores=program_scores,
            garbage_score=garbage, suggestion=suggestion,
        )

    def run(self, poses: ArrayLike) -> list[IntentionEstimate]:
        """`update` over a (T, 3) array of observations, in order; returns the T estimates.

        A bad pose raises as in `update`; the observations before it stay applied.
        """
        arr = np.asarray(poses, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"poses must have shape (T, 3), got {arr.shape}")
        return [self.update(o) for o in arr]
