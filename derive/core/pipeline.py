"""Each model's derivation, run once (cached here), several models at once in parallel."""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

_DERIVED: dict[Any, Any] = {}
#: the models a forked worker derives, by index (set before the fork: nothing is pickled to it)
_FORKED: list = []


def derive(model) -> Any:
    """The derivation of ``model`` (a :class:`derive.core.model.Model`), once."""
    if model not in _DERIVED:
        _DERIVED[model] = model.derivation(model)
    return _DERIVED[model]


def _prepare(model) -> None:
    """What the model's builder computes from the derivation before it builds (its
    ``builder.prepare(model)``, if it has one): done here, once, so that every process forked
    afterwards to build the models inherits it."""
    prepare = getattr(model.builder, "prepare", None)
    if prepare is not None:
        prepare(model)


def _derive_forked(i: int) -> Any:
    model = _FORKED[i]
    # the model goes back by identity: the parent re-attaches its own (a model need not pickle)
    return dataclasses.replace(model.derivation(model), model=None)


def derive_all_in_parallel(models: list) -> None:
    """Derive several models at once, one process each (the results are cached here); each
    builder prepares what it needs from a derivation here, as the derivations arrive."""
    todo = [m for m in models if m not in _DERIVED]
    if len(todo) < 2:
        for m in todo:
            derive(m)
            _prepare(m)
        return
    _FORKED[:] = todo
    try:
        with ProcessPoolExecutor(max_workers=len(todo) - 1, mp_context=mp.get_context("fork")) as pool:
            remote = {pool.submit(_derive_forked, i): todo[i] for i in range(1, len(todo))}
            derive(todo[0])
            _prepare(todo[0])
            for fut in as_completed(remote):
                model = remote[fut]
                _DERIVED[model] = dataclasses.replace(fut.result(), model=model)
                _prepare(model)
    finally:
        _FORKED.clear()


__all__ = ["derive", "derive_all_in_parallel"]
