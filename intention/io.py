"""Save and load program models and lambda_net as one ``.npz`` file each, no pickle.

File layout: the statistics of every emitting state of every program, stacked as plain numeric
arrays (``state_program``, ``state_action``, ``state_phase``, ``state_part``, ``n``,
``segments``, ``mean``, ``cov``, ``resultant``), plus ``meta``, a JSON document stored as a 0-d
unicode array: format name and version, ``kind`` ("model" or "network"), per program its name,
primitives (`cye.types` ``to_dict`` form), floors and ON sub-state counts (``parts``), and for a
network its ``garbage_loop`` (null: the paper's 1/(P+1)). Version 1 files (no sub-states, no
garbage_loop) still load. Files are read with ``np.load(allow_pickle=False)``.
A network is stored as its program models and rebuilt on load (the build is deterministic, so a
loaded network decodes identically); the float statistics round-trip bit for bit.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from cye.types import primitive_from_dict

from .densities import SegmentStats
from .network import Network
from .program_model import ProgramModel, StateModel

__all__ = ["FORMAT", "VERSION", "load_model", "load_network", "save_model", "save_network"]

FORMAT = "cye.intention.cdhmm"
VERSION = 2
_ARRAYS = ("state_program", "state_action", "state_phase", "n", "segments", "mean", "cov",
           "resultant")  # + "state_part" from version 2

PathLike = str | os.PathLike[str]


def _write(path: PathLike, kind: str, models: Sequence[ProgramModel],
           extra: dict[str, Any] | None = None) -> None:
    progs: list[dict[str, Any]] = []
    rows: dict[str, list[Any]] = {k: [] for k in (*_ARRAYS, "state_part")}
    for p, m in enumerate(models):
        progs.append({
            "name": m.name,
            "primitives": [prim.to_dict() for prim in m.primitives],
            "pos_floor": m.pos_floor,
            "sigma_theta_floor": m.sigma_theta_floor,
            "a_min": m.a_min,
            "n_states": m.n_states,
            "parts": list(m.parts),
        })
        for s in m.states:
            st = s.stats
            for key, val in zip((*_ARRAYS, "state_part"),
                                (p, s.action, s.phase, st.n, st.segments, st.mean, st.cov,
                                 st.resultant, s.part), strict=True):
                rows[key].append(val)
    meta = {"format": FORMAT, "version": VERSION, "kind": kind, "programs": progs,
            **(extra or {})}
    arrays = {
        "state_program": np.array(rows["state_program"], dtype=np.int64),
        "state_action": np.array(rows["state_action"], dtype=np.int64),
        "state_phase": np.array(rows["state_phase"], dtype=np.int8),
        "state_part": np.array(rows["state_part"], dtype=np.int64),
        "n": np.array(rows["n"], dtype=np.float64),
        "segments": np.array(rows["segments"], dtype=np.float64),
        "mean": np.array(rows["mean"], dtype=np.float64).reshape(-1, 2),
        "cov": np.array(rows["cov"], dtype=np.float64).reshape(-1, 2, 2),
        "resultant": np.array(rows["resultant"], dtype=np.float64).reshape(-1, 2),
    }
    with open(path, "wb") as fh:
        np.savez_compressed(fh, meta=np.array(json.dumps(meta)), **arrays)


def _read(path: PathLike, kind: str) -> tuple[list[ProgramModel], dict[str, Any]]:
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError) as err:
        raise ValueError(f"cannot read {os.fspath(path)!r} as an intention model file: {err}") \
            from None
    missing = [k for k in ("meta", *_ARRAYS) if k not in data]
    if missing:
        raise ValueError(f"{os.fspath(path)!r}: not an intention model file (missing {missing})")
    try:
        meta = json.loads(str(data["meta"][()]))
    except (json.JSONDecodeError, TypeError) as err:
        raise ValueError(f"{os.fspath(path)!r}: bad meta JSON: {err}") from None
    if meta.get("format") != FORMAT or meta.get("version") not in (1, VERSION):
        raise ValueError(f"{os.fspath(path)!r}: unknown format {meta.get('format')!r} "
                         f"version {meta.get('version')!r}")
    if meta.get("kind") != kind:
        raise ValueError(f"{os.fspath(path)!r} holds a {meta.get('kind')!r}, not a {kind!r}")
    sp = data["state_program"]
    part = data.get("state_part", np.zeros(len(sp), dtype=np.int64))  # version 1: none
    if any(len(a) != len(sp) for a in (part, *(data[k] for k in _ARRAYS))):
        raise ValueError(f"{os.fspath(path)!r}: per-state arrays differ in length")
    models = []
    for p, prog in enumerate(meta["programs"]):
        idx = np.flatnonzero(sp == p)
        if len(idx) != prog["n_states"]:
            raise ValueError(f"{os.fspath(path)!r}: program {p} state count mismatch")
        states = [
            StateModel(
                int(data["state_action"][i]), int(data["state_phase"][i]),
                SegmentStats(float(data["n"][i]), data["mean"][i].copy(), data["cov"][i].copy(),
                             data["resultant"][i].copy(), float(data["segments"][i])),
                int(part[i]),
            )
            for i in idx
        ]
        try:
            models.append(ProgramModel(
                [primitive_from_dict(d) for d in prog["primitives"]], states, name=prog["name"],
                pos_floor=prog["pos_floor"], sigma_theta_floor=prog["sigma_theta_floor"],
                a_min=prog["a_min"], parts=prog.get("parts"),
            ))
        except (TypeError, ValueError, KeyError) as err:
            raise ValueError(f"{os.fspath(path)!r}: program {p}: {err}") from None
    return models, meta


def save_model(path: PathLike, model: ProgramModel) -> None:
    """Write one program model lambda_p to `path` (.npz with embedded JSON meta, no pickle)."""
    _write(path, "model", [model])


def load_model(path: PathLike) -> ProgramModel:
    """Read a program model written by `save_model`; ValueError for anything else."""
    (model,), _ = _read(path, "model")
    return model


def save_network(path: PathLike, network: Network) -> None:
    """Write lambda_net (its program models, in order, and its garbage_loop) to `path`."""
    _write(path, "network", network.models, {"garbage_loop": network.garbage_loop})


def load_network(path: PathLike) -> Network:
    """Read a network written by `save_network` and rebuild it; ValueError for anything else."""
    models, meta = _read(path, "network")
    return Network(models, garbage_loop=meta.get("garbage_loop"))
