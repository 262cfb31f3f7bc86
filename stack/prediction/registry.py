"""The model registry: trained U-Nets by id, for the runtime, the CLI and the server.

A model is a checkpoint ``<id>.pt`` plus metadata ``<id>.json`` in ``HOME/models`` of the data
dir the caller passes (``home``), or the shipped model in ``stack/prediction/models/``
(``zero-shot`` names it). Nothing here reads the environment: the CLI (``--home`` /
``PREDNAV_HOME``) and the server (``Settings.home``) resolve the data dir once and pass it down;
``home=None`` means "no data dir", i.e. the shipped models only.

The JSON repeats the architecture and training summary and records the checkpoint's sha256;
loading checks the file exists, hashes to that sha256, loads, and that its stored config
matches the JSON and the windows the caller asks for. Each failure is a
``ModelError`` that names the file and the reason; an id that is not registered is an
``UnknownNameError`` listing the registered ids.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from stack.core import ConfigError, ModelError, UnknownNameError
from stack.core.config import SubmapConfig
from stack.prediction.checkpoint import file_sha256, load_checkpoint
from stack.prediction.unet import UNet

# Package data of stack.prediction (a wheel install ships it too), read through importlib.resources.
SHIPPED_DIR = Path(str(resources.files("stack.prediction") / "models")).resolve()
SHIPPED_ID = "unet-w0125-shipped"
ZERO_SHOT = "zero-shot"
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,79}$")


@dataclass(frozen=True, slots=True)
class ModelInfo:
    """One registered model (its metadata JSON)."""

    id: str
    path: Path  # the checkpoint file
    shipped: bool
    meta: dict[str, Any]  # the JSON: model (architecture), train, data, eval, sha256, created

    @property
    def width(self) -> float:
        return float(self.meta["model"]["width"])

    @property
    def train(self) -> dict[str, Any]:
        """How it was trained (loss, augmentation, base model); empty for a bare checkpoint."""
        return self.meta.get("train") or {}

    def public(self) -> dict[str, Any]:
        """A JSON-ready summary for listings (``GET /api/models``, ``prednav models``)."""
        return {"id": self.id, "shipped": self.shipped, "file": str(self.path), "width": self.width,
                "loss": self.train.get("loss"), "parameters": self.meta.get("parameters"),
                "created": self.meta.get("created"), "data_hash": self.meta.get("data", {}).get("hash"),
                "eval": self.meta.get("eval", {})}


def prednav_home(home: Path | None) -> Path:
    """The data dir ``home``; ConfigError for None, where a caller must write into a data dir."""
    if home is None:
        raise ConfigError("no data dir given: pass home (prednav --home DIR, or PREDNAV_HOME)")
    return Path(home)


def models_dir(home: Path | None) -> Path:
    """Where trained models of data dir ``home`` live: HOME/models (ConfigError for None)."""
    return prednav_home(home) / "models"


def _search_dirs(home: Path | None) -> list[tuple[Path, bool]]:
    """(directory, shipped) pairs in lookup order: the shipped models first, then HOME/models."""
    return [(SHIPPED_DIR, True)] + ([(Path(home) / "models", False)] if home is not None else [])


def check_id(model_id: str) -> str:
    """``model_id`` if it is a valid id (letters, digits, ``_.-``; not a reserved mode name)."""
    if not _ID.match(model_id) or model_id in (ZERO_SHOT, "none", "oracle", "known-map"):
        raise ModelError(f"invalid model id {model_id!r}: use 1-80 letters, digits, '_', '.', '-' "
                         f"and not a mode name")
    return model_id


def list_models(home: Path | None = None) -> list[ModelInfo]:
    """The shipped model(s) and every model in HOME/models (None: shipped only), sorted by id.

    A metadata file that cannot be read is skipped here (listing must not fail); loading that
    id raises the ModelError.
    """
    found: dict[str, ModelInfo] = {}
    for d, shipped in _search_dirs(home):
        for js in sorted(d.glob("*.json")) if d.is_dir() else ():
            try:
                found.setdefault(js.stem, _info(js, shipped))
            except ModelError:
                continue
    return [found[k] for k in sorted(found)]


def resolve(model: str, home: Path | None = None) -> ModelInfo:
    """The registered model ``model`` ("zero-shot" = the shipped one) of data dir ``home``
    (None: shipped only), or a checkpoint path."""
    if model == ZERO_SHOT:
        model = SHIPPED_ID
    for d, shipped in _search_dirs(home):
        js = d / f"{model}.json"
        if js.is_file():
            return _info(js, shipped)
    path = Path(model)
    if path.suffix == ".pt":
        if not path.is_file():
            raise ModelError(f"model file {path} is missing")
        return ModelInfo(path.stem, path, False, {})
    raise UnknownNameError("model", model, [ZERO_SHOT, *(m.id for m in list_models(home))])


def load_model(model: str | ModelInfo, home: Path | None = None,
               submap: SubmapConfig | None = None) -> tuple[UNet, ModelInfo]:
    """The network of ``model`` (eval mode) in data dir ``home`` and its registry entry, after every check."""
    info = model if isinstance(model, ModelInfo) else resolve(model, home)
    if not info.path.is_file():
        raise ModelError(f"model {info.id!r}: checkpoint {info.path} is missing")
    expected = info.meta.get("sha256")
    if expected is not None and file_sha256(info.path) != expected:
        raise ModelError(f"model {info.id!r}: checkpoint {info.path} does not match the sha256 in its "
                         f"metadata (corrupt or replaced)")
    net, meta = load_checkpoint(info.path)
    if info.meta and info.meta.get("model") != meta["model"]:
        raise ModelError(f"model {info.id!r}: the checkpoint's config {meta['model']} does not match its "
                         f"metadata {info.meta.get('model')}")
    if not info.meta:
        info = ModelInfo(info.id, info.path, False, meta)
    sub = submap or SubmapConfig()
    m = meta["model"]
    if (int(m["input_cells"]), int(m["output_cells"])) != (sub.input_cells, sub.output_cells):
        raise ModelError(f"model {info.id!r} was trained on {m['input_cells']} -> {m['output_cells']} cell "
                         f"windows, but the stack uses {sub.input_cells} -> {sub.output_cells}")
    return net, info


def register(checkpoint: Path, model_id: str, meta: dict[str, Any], home: Path | None = None) -> ModelInfo:
    """Write ``<id>.json`` next to ``checkpoint`` (which must already be in the models dir).

    ``home`` is accepted for symmetry with the other calls; the checkpoint's folder decides.
    """
    check_id(model_id)
    doc = {**meta, "id": model_id, "file": checkpoint.name, "sha256": file_sha256(checkpoint)}
    js = checkpoint.with_suffix(".json")
    js.write_text(json.dumps(doc, indent=1) + "\n")
    return ModelInfo(model_id, checkpoint, checkpoint.parent.resolve() == SHIPPED_DIR, doc)


def occupied_offset(info: ModelInfo) -> float:
    """The model's decision offset on the occupied logit (``decision.occupied_logit_offset``)."""
    return float((info.meta.get("decision") or {}).get("occupied_logit_offset", 0.0))


def set_decision(info: ModelInfo, decision: dict[str, Any]) -> ModelInfo:
    """Store a calibrated decision rule in the model's metadata (the checkpoint is untouched)."""
    js = info.path.with_suffix(".json")
    doc = {**info.meta, "decision": decision}
    js.write_text(json.dumps(doc, indent=1) + "\n")
    return ModelInfo(info.id, info.path, info.shipped, doc)


def _info(js: Path, shipped: bool) -> ModelInfo:
    try:
        doc = json.loads(js.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ModelError(f"model metadata {js} cannot be read: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("model"), dict):
        raise ModelError(f"model metadata {js} has no 'model' section")
    return ModelInfo(js.stem, js.with_name(str(doc.get("file", js.stem + ".pt"))), shipped, doc)
