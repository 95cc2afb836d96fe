"""What the controller core can be told: :class:`ControllerConfig`, validated from its own fields.

Each field carries its valid values as field metadata (``low`` and ``strict`` for a number,
``choices`` for a text); :func:`validate_config` reads them, so a new setting is declared
once, here. The compiled step's configuration record
(:data:`stewart_control._compiled_step.CONFIG`) has one field of the same name per field of
:class:`ControllerConfig` (a text as the index of its value among the choices), filled by
:func:`stewart_control._compiled_step.pack_config` without naming any field.

No numba, no rclpy: the compiled step builds its record from this module.
"""
from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Any, Dict, Tuple

from stewart_model.errors import ParameterError
from stewart_model.feedforward import FEEDFORWARD_MODELS as _feedforward_models
from stewart_model.forward_kinematics import SINGULAR_CONDITION_THRESHOLD
from stewart_model.params import PlatformParams

__all__ = ['FEEDFORWARD_MODELS', 'COMPENSATION_DOFS', 'STALE_ACTIONS', 'ControllerConfig',
           'validate_config', 'field_kinds']

#: Valid feedforward models (the model's one list; ``none`` gives zero feedforward current).
FEEDFORWARD_MODELS: Tuple[str, ...] = _feedforward_models
#: Which pose-error components the coupling compensation acts on.
COMPENSATION_DOFS: Tuple[str, ...] = ('undemanded', 'all')
#: What the controller commands while the leg measurements are stale.
STALE_ACTIONS: Tuple[str, ...] = ('feedforward', 'zero')


def _at_least(default: float, low: float) -> Any:
    """Declare a number field ``>= low``."""
    return field(default=default, metadata={'low': low, 'strict': False})


def _above(default: float, low: float) -> Any:
    """Declare a number field ``> low``."""
    return field(default=default, metadata={'low': low, 'strict': True})


def _one_of(default: str, choices: Tuple[str, ...]) -> Any:
    """Declare a text field, one of ``choices``."""
    return field(default=default, metadata={'choices': choices})


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller core can be told; SI units, unit in the name.

    Attributes
    ----------
    feedforward_model : str
        One of :data:`FEEDFORWARD_MODELS`.
    kp_a_per_m, ki_a_per_m_s, kd_a_s_per_m : float
        PID gains of eq 33 [A/m, A/(m s), A s/m], >= 0.
    integral_limit_a : float
        Bound on the PID integral current [A], > 0.
    coupling_compensation : bool
        Enable the task-space coupling compensation.
    compensation_dofs : str
        ``undemanded``: act only on the DOFs the demand has not moved beyond the thresholds
        since the last reset; ``all``: act on all six.
    demanded_threshold_m, demanded_threshold_rad : float
        A DOF counts as demanded (for the rest of the run) once the demand has moved it this
        far from its first value [m, rad], or demands a rate above this value per second
        [m/s, rad/s]; > 0.
    k_task_p : float
        Task-space proportional gain [-] (pose correction per pose error), >= 0.
    k_task_i_per_s : float
        Task-space integral gain [1/s], >= 0.
    task_correction_limit_m, task_correction_limit_rad : float
        Bound on each component of the pose correction ``delta`` [m, rad], > 0.
    legstate_timeout_s : float
        Leg measurements older than this suspend the feedback [s], > 0.
    stale_action : str
        While stale: ``feedforward`` (feedforward only) or ``zero`` (zero current).
    nominal_dt_s : float
        Step used for the first update after a reset [s], > 0.
    demand_stroke_margin_m : float
        A demand whose legs come closer than this to a stroke end is rejected [m], >= 0.
    demand_condition_limit : float
        A demand whose leg-Jacobian condition number exceeds this is rejected [-], > 1.
    fk_tolerance_m : float
        Forward-kinematics tolerance on the leg lengths [m], > 0.
    fk_max_iterations : int
        Forward-kinematics Newton iterations per step, >= 1.
    estimate_condition_limit : float
        A pose estimate whose leg-Jacobian condition number exceeds this counts as singular:
        not converged, the last estimate is held [-], > 1 (default
        ``forward_kinematics``' threshold).

    Notes
    -----
    The valid range of each field is its metadata (``low``/``strict``, ``choices``), read by
    :func:`validate_config`; the compiled step reads each field by its name.
    """

    feedforward_model: str = _one_of('enhanced', FEEDFORWARD_MODELS)
    kp_a_per_m: float = _at_least(870.0, 0.0)
    ki_a_per_m_s: float = _at_least(2700.0, 0.0)
    kd_a_s_per_m: float = _at_least(44.0, 0.0)
    integral_limit_a: float = _above(10.0, 0.0)
    coupling_compensation: bool = False
    compensation_dofs: str = _one_of('undemanded', COMPENSATION_DOFS)
    demanded_threshold_m: float = _above(1.0e-3, 0.0)
    demanded_threshold_rad: float = _above(1.0e-3, 0.0)
    k_task_p: float = _at_least(4.0, 0.0)
    k_task_i_per_s: float = _at_least(20.0, 0.0)
    task_correction_limit_m: float = _above(0.02, 0.0)
    task_correction_limit_rad: float = _above(0.02, 0.0)
    legstate_timeout_s: float = _above(0.1, 0.0)
    stale_action: str = _one_of('feedforward', STALE_ACTIONS)
    nominal_dt_s: float = _above(1.0e-3, 0.0)
    demand_stroke_margin_m: float = _at_least(0.0, 0.0)
    demand_condition_limit: float = _above(100.0, 1.0)
    fk_tolerance_m: float = _above(1.0e-10, 0.0)
    fk_max_iterations: int = _at_least(30, 1)
    estimate_condition_limit: float = _above(SINGULAR_CONDITION_THRESHOLD, 1.0)

    @classmethod
    def from_params(cls, params: PlatformParams, **overrides: Any) -> 'ControllerConfig':
        """Defaults with the gains and rate of the platform file's ``control`` group.

        Parameters
        ----------
        params : PlatformParams
        **overrides
            Any field of :class:`ControllerConfig`.

        Raises
        ------
        ParameterError
            Unknown field or invalid value (:func:`validate_config`).
        """
        c = params.control
        base = dict(kp_a_per_m=c.kp_a_per_m, ki_a_per_m_s=c.ki_a_per_m_s,
                    kd_a_s_per_m=c.kd_a_s_per_m, nominal_dt_s=1.0 / c.rate_hz)
        base.update(overrides)
        return validate_config(_make_config(base))

    def replace(self, **changes: Any) -> 'ControllerConfig':
        """Return a validated copy with some fields changed (unknown names: ParameterError)."""
        return validate_config(_make_config({**dataclasses.asdict(self), **changes}))


def field_kinds() -> Dict[str, type]:
    """Return each field's type (``bool``, ``int``, ``float`` or ``str``), in field order."""
    hints = typing.get_type_hints(ControllerConfig)
    return {f.name: hints[f.name] for f in dataclasses.fields(ControllerConfig)}


def _make_config(values: dict) -> ControllerConfig:
    names = {f.name for f in dataclasses.fields(ControllerConfig)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ParameterError(f'{unknown[0]}: unknown controller setting; valid settings are '
                             f'{sorted(names)}.')
    return ControllerConfig(**values)


def _check_choice(name: str, value: Any, valid: Tuple[str, ...]) -> None:
    if value not in valid:
        raise ParameterError(f'{name}: {value!r} is not valid; valid values are '
                             f'{", ".join(repr(v) for v in valid)}.')


def _check_number(name: str, value: Any, low: float, strict: bool) -> None:
    ok = (not isinstance(value, bool) and isinstance(value, (int, float))
          and math.isfinite(value) and (value > low if strict else value >= low))
    if not ok:
        rel = '>' if strict else '>='
        raise ParameterError(f'{name}: must be a finite number {rel} {low:g}, got {value!r}.')


def _check_integer(name: str, value: Any, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ParameterError(f'{name}: must be an integer >= {low}, got {value!r}.')


def validate_config(config: ControllerConfig) -> ControllerConfig:
    """Check every field against its metadata; return ``config`` unchanged.

    Raises
    ------
    ParameterError
        Names the field, the bad value and the valid range or choices.
    """
    kinds = field_kinds()
    for f in dataclasses.fields(ControllerConfig):
        value, meta, kind = getattr(config, f.name), f.metadata, kinds[f.name]
        if 'choices' in meta:
            _check_choice(f.name, value, meta['choices'])
        elif kind is bool:
            if not isinstance(value, bool):
                raise ParameterError(f'{f.name}: must be a bool, got {value!r}.')
        elif kind is int:
            _check_integer(f.name, value, meta['low'])
        else:
            _check_number(f.name, value, meta['low'], meta['strict'])
    return config
