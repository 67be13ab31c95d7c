"""Intention interpretation (Figure 1, second block): symbols -> prioritised tasks (the
semantics database of Table 2 as data, `cye.intention.semantics`; multimodal fusion,
`cye.intention.fusion`); program
CDHMMs (§3.2): lambda_p per program (ON/OFF states per action, long ON spans in sub-states),
lambda_net with the shared garbage state, online token passing with dynamic garbage collection
(plus abandon arcs), model update, npz/JSON storage. Deviations from the paper and why:
`cye.intention.program_model` (topology), `cye.intention.decoder` (abandon arcs, epsilon floor),
`cye.intention.network` (optional garbage_loop)."""

from cye.intention.decoder import (
    DEFAULT_LOG_ABANDON,
    DEFAULT_LOG_FLOOR,
    IntentionDecoder,
    IntentionEstimate,
    Suggestion,
)
from cye.intention.densities import (
    POS_FLOOR,
    SIGMA_THETA_FLOOR,
    Density,
    SegmentStats,
    circular_stats,
    log_b,
    log_normal2,
    log_psi,
    log_wrapped_normal,
    mahalanobis,
    merge_moments,
    wrapped_normal_sum,
)
from cye.intention.fusion import FusionConfig, FusionEngine, FusionEvent, Window, fuse, requests
from cye.intention.io import load_model, load_network, save_model, save_network
from cye.intention.network import Network
from cye.intention.program_model import (
    OFF,
    ON,
    STATE_FRAMES,
    Execution,
    ProgramModel,
    StateModel,
    eq10,
    segments_from_labels,
)
from cye.intention.semantics import Semantics, SemanticsError, load_semantics, to_primitive

__all__ = [
    "FusionConfig",
    "FusionEngine",
    "FusionEvent",
    "Semantics",
    "SemanticsError",
    "Window",
    "fuse",
    "load_semantics",
    "requests",
    "to_primitive",
    "DEFAULT_LOG_ABANDON",
    "DEFAULT_LOG_FLOOR",
    "OFF",
    "ON",
    "POS_FLOOR",
    "SIGMA_THETA_FLOOR",
    "STATE_FRAMES",
    "Density",
    "Execution",
    "IntentionDecoder",
    "IntentionEstimate",
    "Network",
    "ProgramModel",
    "SegmentStats",
    "StateModel",
    "Suggestion",
    "circular_stats",
    "eq10",
    "load_model",
    "load_network",
    "log_b",
    "log_normal2",
    "log_psi",
    "log_wrapped_normal",
    "mahalanobis",
    "merge_moments",
    "save_model",
    "save_network",
    "segments_from_labels",
    "wrapped_normal_sum",
]
