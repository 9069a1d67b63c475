"""Configuration files and overrides.

A config is a Python file (``configs/<name>.py``) whose ``get_config()`` returns a nested dict.
Every config starts from ``configs/base.py``, which defines the valid keys.  Overrides are
``dotted.key=value`` strings; the value is parsed as a Python literal where it is one.
"""

from __future__ import annotations

import ast
import copy
import hashlib
import importlib.util
import json
import os
import sys
from pathlib import Path

REPO_CONFIGS = Path(__file__).resolve().parent.parent / "configs"


class ConfigError(ValueError):
    pass


def flatten(cfg: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in cfg.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def resolve_path(name_or_path: str) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".py" and p.exists():
        return p
    for cand in (REPO_CONFIGS / f"{name_or_path}.py", REPO_CONFIGS / p.name):
        if cand.exists() and cand.suffix == ".py":
            return cand
    avail = sorted(x.stem for x in REPO_CONFIGS.glob("*.py"))
    raise ConfigError(f"{name_or_path}: no such config file (configs available: {', '.join(avail)})")


def _load_module(path: Path):
    d = str(path.resolve().parent)
    sys.path.insert(0, d)
    before = set(sys.modules)
    try:
        spec = importlib.util.spec_from_file_location(f"_upright_config_{path.stem}", path)
        mod = importlib.util.module_from_spec(spec)
        try:
            spec.loader.exec_module(mod)
        except Exception as e:
            raise ConfigError(f"{path}: cannot load config ({type(e).__name__}: {e})") from e
    finally:
        sys.path.remove(d)
        for name in set(sys.modules) - before:  # sibling configs imported by this one
            if str(getattr(sys.modules[name], "__file__", "") or "").startswith(d):
                del sys.modules[name]
    if not hasattr(mod, "get_config"):
        raise ConfigError(f"{path}: a config file must define get_config()")
    return mod.get_config()


def base_config() -> dict:
    return _load_module(REPO_CONFIGS / "base.py")


def with_defaults(cfg: dict, defaults: dict | None = None) -> dict:
    """``cfg`` with every key it lacks filled in from ``base.py``: a config saved by an older
    version (a checkpoint's, a workdir's) still loads.  A new key's default keeps the old behaviour."""
    defaults = base_config() if defaults is None else defaults
    if not isinstance(cfg, dict):
        raise ConfigError(f"a config must be a mapping of keys to values, got {type(cfg).__name__}")
    out = dict(cfg)
    for k, v in defaults.items():
        if k not in out:
            out[k] = v
        elif isinstance(v, dict) and isinstance(out[k], dict):
            out[k] = with_defaults(out[k], v)
    return out


def check_keys(cfg: dict, where: str) -> None:
    valid = flatten(base_config())
    unknown = sorted(set(flatten(cfg)) - set(valid))
    if unknown:
        raise ConfigError(f"{where}: unknown config key(s) {unknown}; valid keys are:\n  " + "\n  ".join(sorted(valid)))


def _parse_value(text: str):
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def apply_overrides(cfg: dict, overrides) -> dict:
    cfg = copy.deepcopy(cfg)
    valid = flatten(base_config())
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError(f"override {item!r} must look like key=value")
        key, text = item.split("=", 1)
        key = key.strip()
        if key not in valid:
            raise ConfigError(f"unknown config key {key!r}; valid keys are:\n  " + "\n  ".join(sorted(valid)))
        node = cfg
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        value = _parse_value(text)
        default = valid[key]
        if isinstance(default, bool) and not isinstance(value, bool):
            raise ConfigError(f"{key} must be True or False, got {text!r}")
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise ConfigError(f"{key} must be a number, got {text!r}")
            value = type(default)(value) if isinstance(default, float) else value
        if isinstance(default, list) and isinstance(value, (int, float)):
            value = [value]
        node[parts[-1]] = value
    return cfg


def load_config(name_or_path: str, overrides=()) -> dict:
    path = resolve_path(name_or_path)
    cfg = _load_module(path)
    check_keys(cfg, str(path))
    return apply_overrides(cfg, overrides)


def to_json(cfg: dict) -> str:
    return json.dumps(cfg, sort_keys=True, indent=1)


#: the defaults of retired config sections, which the fingerprint still counts: a run made while they
#: existed keeps its fingerprint (the tilt scorer's, retired 2026-12-20: docs/history.md)
RETIRED_DEFAULTS = {"scorer.views": 4, "scorer.near_frac": 0.5, "scorer.near_max_deg": 45.0, "scorer.candidates": 2,
                    "scorer.top_k": 3, "scorer.rank_coef": 0.0, "scorer.rank_tau_deg": 10.0, "scorer.rivals": False,
                    "scorer.regress_max_deg": 180.0}


def fingerprint(cfg: dict, ignore=("train.num_updates", "train.time_limit_minutes", "train.stop_at_update",
                                   "train.devices")) -> str:
    """Hash of the settings that define a run (its length, and the devices it trains on, may change
    on resume)."""
    flat = {k: v for k, v in flatten(cfg).items() if k not in ignore}
    if not flat.get("model.edge") and flat.get("model.edge_k") == 16:  # the default, unused: as before the key existed
        flat.pop("model.edge_k", None)
    if not any(k.startswith("scorer.") for k in flat):  # the retired tilt scorer's section: as when it existed
        flat.update(RETIRED_DEFAULTS)
    if flat.get("model.encoder_type") != "direction":  # the direction agent's keys, unused: as before they existed
        if flat.get("model.head_fc") == [128]:
            flat.pop("model.head_fc")
        if flat.get("train.direction_coef") == 1.0:
            flat.pop("train.direction_coef")
    if flat.get("model.encoder_type") == "pointnet" and flat.get("model.vn_pool") == "max":  # the defaults: as before the keys existed
        flat.pop("model.encoder_type"), flat.pop("model.vn_pool")
    if flat.get("model.encoder_type") != "frame" and flat.get("model.frame_vectors") == 32:  # unused: as before it existed
        flat.pop("model.frame_vectors")
    if flat.get("oracle.pretrain_views") == 1:  # the default: as before the key existed
        flat.pop("oracle.pretrain_views")
    for k in ("train.init_from", "model.members", "model.local_scales", "model.edge", "augment.cutout", "augment.compose", "model.dropout"):  # unset: the fingerprint of runs made before they existed
        if not flat.get(k):
            flat.pop(k, None)
    return hashlib.sha1(json.dumps(flat, sort_keys=True).encode()).hexdigest()[:12]


def save_json_atomic(obj, path: str) -> None:
    from .data.dataset import atomic_write

    def _w(tmp):
        with open(tmp, "w") as f:
            f.write(json.dumps(obj, sort_keys=True, indent=1) if not isinstance(obj, str) else obj)

    atomic_write(os.fspath(path), _w)


def memo(cache: dict, key, make, keep: int = 16):
    """``cache[key]``, built by ``make()`` the first time; the oldest entry goes past ``keep``.
    The per-process caches of built trainers and their jitted functions (a2c, parallel, train)."""
    if key not in cache:
        if len(cache) >= keep:
            cache.pop(next(iter(cache)))
        cache[key] = make()
    return cache[key]


# ----------------------------------------------------------------------------- the shipped models


def shipped_models_dir() -> Path:
    """``assets/models`` of the repository: where the shipped models are."""
    return Path(__file__).resolve().parent.parent / "assets" / "models"


def default_checkpoint(roughly_upright: bool = False) -> str:
    """The shipped full-sphere model, ``assets/models/orient`` in the repository.  For inputs known
    to be roughly upright: the model its ``defaults.json`` names under ``"roughly_upright"``
    beside it in ``assets/models`` where that is in this checkout, ``orient`` itself (its answer
    then kept to the upper half) where the file says ``"orient"``, and the shipped hemisphere
    model ``orient_tilted`` where the file says nothing (the models shipped before 2026-12-17)."""
    models = shipped_models_dir()
    if roughly_upright:
        name = str(shipped_defaults().get("roughly_upright", "orient_tilted"))
        if name != "orient" and (models / name).is_dir():
            return str(models / name)
    return str(models / "orient")


def shipped_defaults() -> dict:
    """How the shipped full-sphere model is served: ``assets/models/orient/defaults.json``, written
    when it was chosen (``{"roughly_upright": "orient" | "orient_tilted", "why_roughly_upright": ...}``);
    ``{}`` where there is none (before it existed ``orient_tilted`` served roughly upright inputs)."""
    path = shipped_models_dir() / "orient" / "defaults.json"
    if not path.exists():
        return {}
    try:
        with open(path) as f:
            out = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        raise ConfigError(f"{path}: unreadable ({e})") from None
    if not isinstance(out, dict):
        raise ConfigError(f"{path}: expected a JSON object, got {type(out).__name__}")
    return out
