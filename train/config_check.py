"""Check a composed config before anything is built, so a typo is one line naming the key and the fix.

Hydra reports unknown override keys itself; what it cannot see is a key that exists in YAML (or was
added with ``+``) but that the ``_target_`` does not accept, or a required argument left out, which
otherwise surface as a long ``InstantiationException`` from deep inside.
"""

from __future__ import annotations

import difflib
import inspect
from typing import Any

from hydra.utils import get_object
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import InterpolationResolutionError, MissingMandatoryValue

from uavloc.errors import ConfigError

_HYDRA_KEYS = {"_target_", "_partial_", "_recursive_", "_convert_", "_args_"}


def resolve_or_explain(cfg: DictConfig) -> None:
    """Resolve every interpolation; a missing ``???`` value becomes a one-line error naming the key."""
    try:
        OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    except MissingMandatoryValue as exc:
        key = exc.full_key or "?"
        raise ConfigError(
            f"config key '{key}' has no value: set it on the command line, e.g. {key}=..."
        ) from None
    except InterpolationResolutionError as exc:
        raise ConfigError(f"config key '{exc.full_key}': {exc.msg}") from None


def check_factories(cfg: DictConfig) -> None:
    """``model.optimizer`` / ``model.scheduler`` must be ``_target_`` nodes (or null for no schedule).

    A shell that brace-expands an unquoted ``model.scheduler={...}`` hands Hydra a plain string,
    which otherwise fails only once fitting has started.
    """
    for key in ("optimizer", "scheduler"):
        node = OmegaConf.select(cfg, f"model.{key}", default=None)
        if node is not None and not isinstance(node, DictConfig):
            raise ConfigError(
                f"model.{key}={node!r} is not a config node: give one with _target_ and _partial_: true "
                f"(in a shell, quote a braced override so it is not brace-expanded: 'model.{key}={{...}}')"
            )


def check_targets(cfg: Any, path: str = "") -> None:
    """Walk ``cfg``; for every ``_target_`` node check its keys against the target's signature."""
    if isinstance(cfg, DictConfig):
        keys = list(cfg.keys())
        if "_target_" in keys:
            _check_node(cfg, path)
        for key in keys:
            if key in _HYDRA_KEYS:
                continue
            child = cfg._get_node(key)
            if isinstance(child, (DictConfig, ListConfig)):
                check_targets(child, f"{path}.{key}" if path else str(key))
    elif isinstance(cfg, ListConfig):
        for i, child in enumerate(cfg):
            check_targets(child, f"{path}[{i}]")


def _check_node(node: DictConfig, path: str) -> None:
    target_name = node["_target_"]
    try:
        target = get_object(target_name)
    except Exception:
        raise ConfigError(
            f"config key '{path}._target_': cannot import '{target_name}'; check the spelling of the class path"
        ) from None
    try:
        signature = inspect.signature(target)
    except (TypeError, ValueError):
        return  # builtins without a signature: let Hydra try
    params = signature.parameters
    accepts_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    named = {n for n, p in params.items() if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)}
    given = {str(k) for k in node.keys() if k not in _HYDRA_KEYS}
    if not accepts_any:
        for key in sorted(given - named):
            close = difflib.get_close_matches(key, named, n=1)
            hint = (
                f"did you mean '{path}.{close[0]}'?" if close else f"valid keys: {', '.join(sorted(named))}"
            )
            raise ConfigError(f"unknown config key '{path}.{key}' for {target_name}: {hint}")
    if node.get("_partial_", False):
        return
    for name, param in params.items():
        if (
            param.kind in (param.VAR_POSITIONAL, param.VAR_KEYWORD)
            or param.default is not inspect.Parameter.empty
        ):
            continue
        if name not in given:
            raise ConfigError(f"missing config key '{path}.{name}' for {target_name}: set {path}.{name}=...")
