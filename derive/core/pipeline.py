"""Each model's derivation, run once (cached here), several models at once in parallel."""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor
from typing import Any

_DERIVED: dict[Any, Any] = {}
#: the models a forked worker derives, by index (set before the fork: nothing is pickled to it)
_FORKED: list = []


def derive(model) -> Any:
    """The derivation of ``model`` (a :class:`derive.core.model.Model`), once."""
    if model not in _DERIVED:
        _DERIVED[model] = model.derivation(model)
    return _DERIVED[model]


def _derive_forked(i: int) -> Any:
    model = _FORKED[i]
    # the model goes back by identity: the parent re-attaches its own (a model need not pickle)
    return dataclasses.replace(model.derivation(model), model=None)


def derive_all_in_parallel(models: list) -> None:
    """Derive several models at once, one process each (the results are cached here)."""
    todo = [m for m in models if m not in _DERIVED]
    if len(todo) < 2:
        for m in todo:
            derive(m)
        return
    _FORKED[:] = todo
    try:
        with ProcessPoolExecutor(max_workers=len(todo) - 1, mp_context=mp.get_context("fork")) as pool:
            remote = {i: pool.submit(_derive_forked, i) for i in range(1, len(todo))}
            derive(todo[0])
            for i, fut in remote.items():
                _DERIVED[todo[i]] = dataclasses.replace(fut.result(), model=todo[i])
    finally:
        _FORKED.clear()


__all__ = ["derive", "derive_all_in_parallel"]
