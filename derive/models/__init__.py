"""The registry: every model of the robot (one folder each) and the components beside them.

``MODELS`` is the one list of models (name -> declaration, the default model first);
``COMPONENTS`` the components (the AL5A arm). A model outside this folder is loaded with
:func:`load_model_folder` and generated with ``derive.generate.write_all(out, models=...)``.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from ..core import pipeline
from ..core.model import Component, Model
from . import al5a, mobile_manipulator, paper, rigid_body, skid_steer

MODELS: dict[str, Model] = {m.name: m for m in (paper.MODEL, rigid_body.MODEL, skid_steer.MODEL,
                                                 mobile_manipulator.MODEL)}
COMPONENTS: dict[str, Component] = {al5a.COMPONENT.name: al5a.COMPONENT}
#: the model generated at the top of generated/
DEFAULT_MODEL = next(iter(MODELS))


def derive(model: Model | str = DEFAULT_MODEL):
    """The derivation of ``model`` (a declaration, or the name of one in ``MODELS``), once."""
    return pipeline.derive(MODELS[model] if isinstance(model, str) else model)


def load_model_folder(path: str | Path) -> Model:
    """The declaration ``MODEL`` of the model in the folder ``path`` (a package: its
    ``__init__.py`` builds the :class:`~derive.core.model.Model`), imported as a package of its own."""
    path = Path(path).resolve()
    init = path / "__init__.py"
    if not init.is_file():
        raise FileNotFoundError(f"{path} is not a model folder: it has no __init__.py")
    name = f"derive_model_{path.name}"
    if name in sys.modules and Path(sys.modules[name].__file__).resolve() == init:
        return sys.modules[name].MODEL
    spec = importlib.util.spec_from_file_location(name, init, submodule_search_locations=[str(path)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    model = getattr(module, "MODEL", None)
    if not isinstance(model, Model):
        raise TypeError(f"{init} does not define MODEL, a derive.core.model.Model")
    return model


__all__ = ["MODELS", "COMPONENTS", "DEFAULT_MODEL", "derive", "load_model_folder"]
