"""Saving and loading models without pickle: one safetensors file, JSON config in its header.

A file holds named tensors (raw little-endian arrays, which safetensors reads without executing
anything) and a metadata entry ``cye`` with a JSON document: a format tag, a version and the
model's configuration. Nothing here calls `pickle` or `torch.load`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save_file
from torch import Tensor

from cye.recognition.hmm.emissions import emission_from_config
from cye.recognition.hmm.model import HMM
from cye.recognition.hmm.topology import Topology

__all__ = ["FORMAT_VERSION", "load_hmm", "load_tensors", "save_hmm", "save_tensors"]

FORMAT_VERSION = 1
_DTYPES = {"float64": torch.float64, "float32": torch.float32}


def save_tensors(path: str | os.PathLike, tensors: dict[str, Tensor], config: dict) -> None:
    """Write ``tensors`` and the JSON-serialisable ``config`` (with ``format`` set) to ``path``."""
    if "format" not in config:
        raise ValueError("config must name its 'format'")
    doc = json.dumps({"version": FORMAT_VERSION, **config}, allow_nan=False)
    flat = {k: v.detach().to("cpu").contiguous().clone() for k, v in tensors.items()}
    save_file(flat, os.fspath(path), metadata={"cye": doc})


def load_tensors(
    path: str | os.PathLike, *, expect_format: str, device: torch.device | str | None = None
) -> tuple[dict[str, Tensor], dict]:
    """Read a file written by `save_tensors`; raise ValueError if it is not of ``expect_format``."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no such model file: {p}")
    try:
        with safe_open(os.fspath(p), framework="pt", device="cpu") as f:
            meta = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 - safe_open API
    except (SafetensorError, OSError, ValueError) as exc:
        raise ValueError(f"{p} is not a safetensors model file: {exc}") from None
    try:
        config = json.loads(meta["cye"])
    except (KeyError, json.JSONDecodeError):
        raise ValueError(f"{p} has no cye model header") from None
    if config.get("format") != expect_format:
        raise ValueError(f"{p} holds a {config.get('format')!r}, expected {expect_format!r}")
    if int(config.get("version", 0)) > FORMAT_VERSION:
        raise ValueError(f"{p} has format version {config['version']}, newer than "
                         f"{FORMAT_VERSION} which this code reads")
    if device is not None:
        tensors = {k: v.to(device) for k, v in tensors.items()}
    return tensors, config


def hmm_config(model: HMM) -> dict:
    """JSON description of an HMM's structure and dtype."""
    return {**model.config(), "dtype": str(model.dtype).removeprefix("torch.")}


def hmm_from_state(
    config: dict, tensors: dict[str, Tensor], device: torch.device | str | None = None
) -> HMM:
    """Rebuild an HMM from `hmm_config` output and its ``state_dict`` tensors."""
    dtype = _DTYPES.get(str(config.get("dtype", "float64")))
    if dtype is None:
        raise ValueError(f"unsupported dtype {config.get('dtype')!r}")
    em = emission_from_config(config["emission"], dtype=dtype, device=device)
    model = HMM(em, Topology.from_config(config["topology"]))
    try:
        model.load_state_dict({k: v.to(dtype) for k, v in tensors.items()}, strict=True)
    except RuntimeError as exc:
        raise ValueError(f"model tensors do not match the model's config: {exc}") from None
    return model


def save_hmm(model: HMM, path: str | os.PathLike) -> None:
    """Save one `HMM` to a safetensors file (no pickle)."""
    save_tensors(path, model.state_dict(), {"format": "cye.hmm", "model": hmm_config(model)})


def load_hmm(path: str | os.PathLike, *, device: torch.device | str | None = None) -> HMM:
    """Load an `HMM` written by `save_hmm`."""
    tensors, config = load_tensors(path, expect_format="cye.hmm", device=device)
    return hmm_from_state(config["model"], tensors, device)
