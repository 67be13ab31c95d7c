"""Intention interpretation (Figure 1, second block): symbols -> prioritised tasks; program
CDHMMs (§3.2): lambda_p per program, lambda_net with the shared garbage state, online token
passing with dynamic garbage collection, model update, npz/JSON storage."""

from cye.intention.decoder import (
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
from cye.intention.io import load_model, load_network, save_model, save_network
from cye.intention.network import Network
from cye.intention.program_model import (
    OFF,
    ON,
    Execution,
    ProgramModel,
    StateModel,
    eq10,
    segments_from_labels,
)

__all__ = [
    "DEFAULT_LOG_FLOOR",
    "OFF",
    "ON",
    "POS_FLOOR",
    "SIGMA_THETA_FLOOR",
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
