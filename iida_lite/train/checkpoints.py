"""Model checkpoints: what ``save_model`` writes and ``load_model`` rebuilds.

A checkpoint file is one header line, ``iida-lite-model <version> sha256=<hex>``, followed by a
``torch.save`` archive of plain values (spec, state dict, training config, extra). The digest
covers every byte of the archive and is checked before anything is unpickled: torch's zip
reader does not check its CRCs, so a flipped byte could otherwise load as changed weights.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
from pathlib import Path
from typing import Any

import torch

from iida_lite.data.context import ContextSampling
from iida_lite.io import atomic_path
from iida_lite.models.dynamics import DynamicsModel
from iida_lite.models.registry import make_model
from iida_lite.train.loop import TrainConfig, resolve_device

CHECKPOINT_FORMAT = "iida-lite-model"
CHECKPOINT_VERSION = 2


# ---------------------------------------------------------------------- checkpoints
_PLAIN = (str, int, float, bool, type(None), torch.Tensor)


def _check_plain(obj: Any, where: str) -> None:
    """Checkpoints are loaded with ``weights_only=True``: only plain containers are allowed."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not isinstance(k, str | int):
                raise TypeError(f"{where}: dict keys must be str or int; got {k!r}")
            _check_plain(v, f"{where}[{k!r}]")
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            _check_plain(v, f"{where}[{i}]")
    elif not isinstance(obj, _PLAIN):
        raise TypeError(f"{where} is a {type(obj).__name__}; checkpoints store only dict, "
                        "list, tuple, str, int, float, bool, None and torch tensors")


def save_model(model: DynamicsModel, path: str | Path, extra: dict[str, Any] | None = None,
               config: TrainConfig | None = None, half: bool = False) -> Path:
    """Write a checkpoint atomically (``iida_lite.io.atomic_path``).

    Stores ``model.spec`` (name + build arguments), the full ``state_dict`` (normaliser
    included), the training config (``config`` or the one ``fit`` attached to the model) and
    ``extra`` (plain values only: dict, list, str, numbers, None, tensors). ``half=True`` stores
    the float32 parameters (not the buffers: normaliser statistics keep full precision) as
    float16, half the size; ``load_model`` casts them back to float32.
    """
    if getattr(model, "spec", None) is None:
        raise ValueError("this model has no spec; build it with make_model(...) so that "
                         "load_model can rebuild it")
    config = config if config is not None else getattr(model, "train_config", None)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "spec": model.spec,
        "state_dict": _state(model, half),
        "config": None if config is None else dataclasses.asdict(config),
        "extra": extra,
    }
    _check_plain(payload["spec"], "model.spec")
    _check_plain(payload["config"], "config")
    _check_plain(extra, "extra")
    buf = io.BytesIO()
    torch.save(payload, buf)
    body = buf.getvalue()
    header = f"{CHECKPOINT_FORMAT} {CHECKPOINT_VERSION} sha256={hashlib.sha256(body).hexdigest()}\n"
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(header.encode() + body)
    return path


def _state(model: DynamicsModel, half: bool) -> dict[str, torch.Tensor]:
    params = {name for name, _ in model.named_parameters()}
    state = {}
    for k, v in model.state_dict().items():
        v = v.detach().cpu().clone()
        if half and k in params and v.dtype == torch.float32:
            v = v.to(torch.float16)
        state[k] = v
    return state


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """The raw checkpoint dict (``spec``, ``state_dict``, ``config``, ``extra``)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no model checkpoint at {path}")
    retrain = "Delete it and train the model again."
    raw = path.read_bytes()
    head, _, body = raw.partition(b"\n")
    words = head.decode("ascii", "replace").split(" ")
    if len(words) != 3 or words[0] != CHECKPOINT_FORMAT or not words[2].startswith("sha256="):
        raise ValueError(f"{path} is not an iida-lite model checkpoint of version "
                         f"{CHECKPOINT_VERSION} (no checkpoint header). {retrain}")
    if words[1] != str(CHECKPOINT_VERSION):
        raise ValueError(f"{path} has checkpoint version {words[1]}; this iida-lite reads "
                         f"version {CHECKPOINT_VERSION}. {retrain}")
    if hashlib.sha256(body).hexdigest() != words[2][len("sha256="):]:
        raise ValueError(f"{path} does not match its digest: the file was changed or damaged "
                         f"after it was written. {retrain}")
    try:
        ckpt = torch.load(io.BytesIO(body), map_location="cpu", weights_only=True)
    except Exception as err:  # not a torch archive, or foreign pickled objects
        raise ValueError(f"{path} is not a readable iida-lite model checkpoint (truncated, or "
                         f"not written by save_model): {type(err).__name__}: {err}") from err
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not an iida-lite model checkpoint")
    if ckpt.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"{path} has checkpoint version {ckpt.get('version')}; this iida-lite "
                         f"reads version {CHECKPOINT_VERSION}. Retrain the model.")
    return ckpt


def load_model(path: str | Path, device: str | torch.device = "cpu") -> DynamicsModel:
    """Rebuild a model saved by ``save_model`` (via ``make_model``) with its exact weights.

    The returned model is in eval mode on ``device`` (``"auto"`` allowed); its training config,
    if one was saved, is ``model.train_config`` and ``extra`` is ``model.checkpoint_extra``.
    """
    ckpt = load_checkpoint(path)
    spec = ckpt["spec"]
    try:
        model = make_model(spec["name"], spec["state_dim"], spec["action_dim"],
                           spec["param_dim"], **spec["overrides"])
    except KeyError as err:
        raise ValueError(f"{path}: cannot rebuild model {spec.get('name')!r}: {err}") from err
    try:
        model.load_state_dict(ckpt["state_dict"])
    except RuntimeError as err:
        raise ValueError(f"{path}: weights do not match model {spec['name']!r}: {err}") from err
    model.spec = spec
    if ckpt.get("config") is not None:
        fields = dict(ckpt["config"])
        if isinstance(fields.get("sampling"), dict):
            fields["sampling"] = ContextSampling(**fields["sampling"])
        model.train_config = TrainConfig(**fields)
    model.checkpoint_extra = ckpt.get("extra")
    return model.to(resolve_device(device)).eval()
