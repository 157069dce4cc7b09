"""The models' parameter classes, by model name: the one place that knows every model's class."""

from __future__ import annotations

from .errors import InputError
from .params import Params, RigidBodyParams, SkidControllerParams, SkidSteerParams
from .paramset import ParamSet
from .whole_body import ManipulatorControllerParams, ManipulatorParams

#: the parameter class of each model of the platform
MODEL_PARAMS: dict[str, type[Params]] = {"paper": Params, "rigid_body": RigidBodyParams,
                                         "skid_steer": SkidSteerParams}
#: the parameter class of the controller designed on each model (default: the model's own)
CONTROLLER_PARAMS: dict[str, type[ParamSet]] = {"skid_steer": SkidControllerParams,
                                      "mobile_manipulator": ManipulatorControllerParams}
#: the whole-body models: their parameters, which a platform's run cannot take
WHOLE_BODY_PARAMS: dict[str, type[ParamSet]] = {"mobile_manipulator": ManipulatorParams}


def controller_params_class(model: str) -> type[ParamSet]:
    """The parameter class of the controller designed on ``model``: its ``Params``, or for the
    skid-steer model :class:`SkidControllerParams` (model estimate plus limits and inner gains),
    for the mobile manipulator :class:`~a4wd1_codegen.whole_body.ManipulatorControllerParams`."""
    if model in CONTROLLER_PARAMS:
        return CONTROLLER_PARAMS[model]
    return params_class(model)


def params_class(model: str) -> type[Params]:
    """The parameter class of the platform model ``model``."""
    if model in WHOLE_BODY_PARAMS:
        raise InputError(f"the {model} model has the arm's state and inputs: run it with `a4wd1 manipulator` "
                         "or a4wd1_codegen.manipulator (ManipulatorParams, run_manipulator), not as a platform model")
    try:
        return MODEL_PARAMS[model]
    except (KeyError, TypeError):
        raise InputError(f"unknown model {model!r}: expected one of {', '.join(MODEL_PARAMS)}") from None
