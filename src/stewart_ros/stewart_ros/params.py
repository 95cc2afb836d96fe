"""Node parameters from one table: declare, coerce, validate, read — the same way in every node.

A node lists its parameters as :class:`Param` rows (name, default, unit, description, range or
choices, read-only) and calls :func:`declare_parameters`; it gets back the validated values,
ready for its frozen config dataclass. The same table gives the descriptor every parameter
carries (description with unit, range, read-only; STYLE.md item 3), the run-time validation of
writable parameters (:func:`validate_changes`) and the parameters tables of the docs
(:func:`markdown_table`).

Coercion: ``-p cycles:=2`` or a YAML ``2`` reaches rclpy as an INTEGER; for a parameter
declared DOUBLE (or ``[0, 1]`` for a DOUBLE_ARRAY) the value is converted before declaring,
as users expect from a number, at start and at run time alike (``ros2 param set /controller
kp_a_per_m 1000`` through ``SetParameters``: a pre-set-parameters callback converts it before
rclpy's type check, which would refuse it). Anything else of the wrong type, out of range or
not among the choices raises :class:`stewart_model.errors.ParameterError` naming the
parameter, the value and what is valid — the node's ``main`` turns that into a one-line
message and exit code 2.

A parameter given to a node that it does not declare (a typo, a stale parameter file) is
ignored by rclpy without a word; :func:`warn_undeclared_overrides` names it in one warning.
It warns rather than refuses because rclpy cannot tell a node-specific entry from a shared
``/**:`` section of a file that several nodes read (the ROS idiom for e.g. ``use_sim_time``),
which every node but one legitimately does not declare.
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from stewart_model.errors import ParameterError

__all__ = ['Param', 'declare_parameters', 'resolve_parameters', 'validate_value',
           'validate_changes', 'descriptor', 'markdown_table', 'help_text', 'coerce_parameter',
           'undeclared_overrides', 'warn_undeclared_overrides', 'ROS_BUILTIN_PARAMETERS']

#: Parameters every rclpy node has; accepted (and ignored) by :func:`resolve_parameters`.
ROS_BUILTIN_PARAMETERS = ('use_sim_time', 'start_type_description_service')

_KINDS = {
    'bool': ParameterType.PARAMETER_BOOL, 'int': ParameterType.PARAMETER_INTEGER,
    'float': ParameterType.PARAMETER_DOUBLE, 'str': ParameterType.PARAMETER_STRING,
    'float[]': ParameterType.PARAMETER_DOUBLE_ARRAY,
    'int[]': ParameterType.PARAMETER_INTEGER_ARRAY,
    'str[]': ParameterType.PARAMETER_STRING_ARRAY,
    'bool[]': ParameterType.PARAMETER_BOOL_ARRAY,
}


def _kind_of(default: Any) -> str:
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'int'
    if isinstance(default, float):
        return 'float'
    if isinstance(default, str):
        return 'str'
    if isinstance(default, (list, tuple)) and default:
        return _kind_of(default[0]) + '[]'
    raise TypeError(f'cannot infer a parameter type from {default!r}: give kind=')


@dataclass(frozen=True)
class Param:
    """One node parameter.

    Attributes
    ----------
    name : str
        ROS parameter name.
    default : Any
        Default value (``None`` with an array ``kind``: an empty array).
    unit : str
        SI unit (``'1'`` for a count or ratio, ``''`` for text and flags).
    description : str
        What it sets, in a phrase.
    low, high : float, optional
        Inclusive range of a number (each element of a number array).
    choices : tuple of str
        Valid values of a text parameter.
    read_only : bool
        Cannot change after start (most parameters; the node reads them once).
    kind : str, optional
        ``bool | int | float | str | float[] | int[] | str[] | bool[]``; inferred from the
        default when omitted.
    length : int, optional
        Required length of an array.
    """

    name: str
    default: Any
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = True
    kind: str | None = None
    length: int | None = None

    @property
    def type_name(self) -> str:
        """The parameter's type (``float``, ``str[]``, ...)."""
        return self.kind or _kind_of(self.default)

    @property
    def ros_type(self) -> int:
        """rcl_interfaces ParameterType of the parameter."""
        return _KINDS[self.type_name]

    def valid_text(self) -> str:
        """Describe the valid values, for messages and docs."""
        parts = []
        if self.choices:
            parts.append('one of ' + ', '.join(repr(c) for c in self.choices))
        if self.low is not None or self.high is not None:
            def fmt(x: float) -> str:
                return str(int(x)) if self.type_name.startswith('int') else f'{x:g}'
            lo = '-inf' if self.low is None else fmt(self.low)
            hi = 'inf' if self.high is None else fmt(self.high)
            parts.append(f'[{lo}, {hi}]' + (f' {self.unit}' if self.unit not in ('', '1') else ''))
        if self.length is not None:
            parts.append(f'{self.length} values')
        return '; '.join(parts) or f'any {self.type_name}'


def descriptor(param: Param) -> ParameterDescriptor:
    """Build the ParameterDescriptor of ``param``.

    Description with unit and valid values, type, range, read-only.
    """
    unit = f' [{param.unit}]' if param.unit else ''
    valid = f' Valid: {param.valid_text()}.' if (param.choices or param.low is not None
                                                 or param.high is not None
                                                 or param.length is not None) else ''
    d = ParameterDescriptor(name=param.name, type=param.ros_type,
                            description=f'{param.description}{unit}.{valid}',
                            read_only=param.read_only)
    if param.type_name in ('float', 'float[]') and param.low is not None \
            and param.high is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(param.low),
                                                     to_value=float(param.high), step=0.0)]
    if param.type_name in ('int', 'int[]') and param.low is not None and param.high is not None:
        d.integer_range = [IntegerRange(from_value=int(param.low), to_value=int(param.high),
                                        step=1)]
    return d


def _number(param: Param, value: Any, integer: bool) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'parameter {param.name}: {value!r} is not a number; valid: '
                             f'{param.valid_text()}')
    if integer and not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ParameterError(f'parameter {param.name}: {value!r} is not an integer; '
                                 f'valid: {param.valid_text()}')
    if not integer:
        value = float(value)
        if not math.isfinite(value):
            raise ParameterError(f'parameter {param.name}: {value!r} is not finite; valid: '
                                 f'{param.valid_text()}')
    if (param.low is not None and value < param.low) or (param.high is not None
                                                         and value > param.high):
        raise ParameterError(f'parameter {param.name}: {value!r} is out of range; valid: '
                             f'{param.valid_text()}')
    return value


def validate_value(param: Param, value: Any) -> Any:
    """Coerce ``value`` to the parameter's type and check it; return the value to use.

    Raises
    ------
    ParameterError
        Names the parameter, the bad value and what is valid.
    """
    kind = param.type_name
    if kind.endswith('[]'):
        if value is None:
            value = []
        if isinstance(value, (str, bytes)) or not isinstance(value, Iterable):
            raise ParameterError(f'parameter {param.name}: {value!r} is not an array of '
                                 f'{kind[:-2]}')
        element = Param(param.name, None, param.unit, param.description, param.low, param.high,
                        param.choices, kind=kind[:-2])
        out = [validate_value(element, v) for v in value]
        if param.length is not None and len(out) != param.length:
            raise ParameterError(f'parameter {param.name}: expected {param.length} values, '
                                 f'got {len(out)} ({list(value)!r})')
        return out
    if kind == 'float':
        return _number(param, value, integer=False)
    if kind == 'int':
        return _number(param, value, integer=True)
    if kind == 'bool':
        if not isinstance(value, bool):
            raise ParameterError(f'parameter {param.name}: {value!r} is not true/false')
        return value
    if not isinstance(value, str):
        raise ParameterError(f'parameter {param.name}: {value!r} is not text; valid: '
                             f'{param.valid_text()}')
    if param.choices and value not in param.choices:
        raise ParameterError(f'parameter {param.name}: {value!r} is not valid; valid: '
                             f'{param.valid_text()}')
    return value


def coerce_parameter(param: Param | None, given: Parameter) -> Parameter:
    """Return ``given`` as a DOUBLE (array) when ``param`` is one and ``given`` is INTEGER.

    Anything else is returned unchanged, for the validation to accept or refuse by name.
    """
    if param is None:
        return given
    if param.type_name == 'float' and given.type_ == Parameter.Type.INTEGER:
        return Parameter(given.name, Parameter.Type.DOUBLE, float(given.value))
    if param.type_name == 'float[]' and given.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(given.name, Parameter.Type.DOUBLE_ARRAY,
                         [float(v) for v in given.value])
    return given


#: Parameter rows of each node whose run-time updates are coerced (one callback per node:
#: rclpy concatenates what its pre-set callbacks return, so two would duplicate the list).
_COERCED: weakref.WeakKeyDictionary[Node, dict[str, Param]] = weakref.WeakKeyDictionary()


def _coerce_updates(node: Node, table: Sequence[Param]) -> None:
    rows = _COERCED.get(node)
    if rows is None:
        rows = _COERCED[node] = {}
        known = rows            # the callback holds the rows, not the node

        def coerce(parameters: list[Parameter]) -> list[Parameter]:
            return [coerce_parameter(known.get(p.name), p) for p in parameters]
        node.add_pre_set_parameters_callback(coerce)
    rows.update({p.name: p for p in table})


def declare_parameters(node: Node, table: Sequence[Param]) -> dict[str, Any]:
    """Declare every parameter of ``table`` on ``node`` and return the validated values.

    Overrides (``--ros-args -p``, parameter files, ``Node(parameter_overrides=...)``) are
    coerced to the declared type and validated first, so a bad one raises a clear
    ParameterError instead of rclpy's type or range exception. Run-time updates of a DOUBLE
    parameter to an INTEGER (``ros2 param set ... 1000``) are converted the same way.
    """
    _coerce_updates(node, table)
    # rclpy keeps the overrides of the node in this mapping and applies them on declare; the
    # coercion has to happen before that (there is no public hook).
    overrides: dict[str, Parameter] = getattr(node, '_parameter_overrides', {})
    values: dict[str, Any] = {}
    for p in table:
        given = overrides.get(p.name)
        if given is not None and given.type_ != Parameter.Type.NOT_SET:
            value = validate_value(p, given.value)
            overrides[p.name] = Parameter(p.name, Parameter.Type(p.ros_type), value)
        default = validate_value(p, p.default)
        initial: Any = default
        if p.type_name.endswith('[]') and not default:
            initial = Parameter.Type(p.ros_type)   # an empty array needs its type, not []
        node.declare_parameter(p.name, initial, descriptor(p))
        try:
            value = node.get_parameter(p.name).value
        except ParameterUninitializedException:
            value = []                             # an empty array stays uninitialised
        values[p.name] = validate_value(p, [] if value is None else value)
    return values


def resolve_parameters(table: Sequence[Param], given: Mapping[str, Any], *,
                       node: str = 'node') -> dict[str, Any]:
    """Return the values a node declaring ``table`` with the overrides ``given`` would get.

    Without rclpy: what the in-process engine uses, so both engines configure the cores alike.

    Raises
    ------
    ParameterError
        An unknown parameter name (with the valid ones) or an invalid value.
    """
    names = {p.name for p in table}
    unknown = sorted(set(given) - names - set(ROS_BUILTIN_PARAMETERS))
    if unknown:
        raise ParameterError(f'{node}: unknown parameter {unknown[0]!r}; valid: '
                             f'{", ".join(sorted(names))}')
    return {p.name: validate_value(p, given[p.name] if p.name in given else p.default)
            for p in table}


def validate_changes(table: Sequence[Param], parameters: Sequence[Parameter]
                     ) -> SetParametersResult:
    """Set-parameters callback body: reject a change of a table parameter with the reason."""
    by_name: Mapping[str, Param] = {p.name: p for p in table}
    for change in parameters:
        p = by_name.get(change.name)
        if p is None:
            continue
        try:
            validate_value(p, change.value)
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err))
    return SetParametersResult(successful=True)


def undeclared_overrides(node: Node) -> list[str]:
    """Return the names given to ``node`` (``-p``, parameter files) that it has not declared.

    rclpy's built-in parameters (:data:`ROS_BUILTIN_PARAMETERS`) do not count.
    """
    given = getattr(node, '_parameter_overrides', {})
    return sorted(n for n in given if not node.has_parameter(n)
                  and n not in ROS_BUILTIN_PARAMETERS)


def warn_undeclared_overrides(node: Node) -> list[str]:
    """Log one warning naming the parameters ``node`` was given and ignores; return them."""
    unknown = undeclared_overrides(node)
    if unknown:
        valid = ', '.join(sorted(n for n in node.list_parameters([], 0).names
                                 if n not in ROS_BUILTIN_PARAMETERS))
        node.get_logger().warning(
            f'ignoring parameter{"s" if len(unknown) > 1 else ""} this node does not declare: '
            f'{", ".join(unknown)} (a typo or a stale parameter file?); valid: {valid}')
    return unknown


def help_text(name: str, table: Sequence[Param], summary: str = '') -> str:
    """Return the ``--help`` text of node ``name``: usage and one entry per parameter."""
    lines = [f'usage: {name} [-h] [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] '
             '[-r __ns:=NS] ...]', '']
    if summary:
        lines += [summary, '']
    lines.append('parameters (name: type, default, unit; valid values; description):')
    for p in table:
        default = '' if p.default in (None, [], ()) else repr(p.default)
        constrained = (p.choices or p.low is not None or p.high is not None
                       or p.length is not None)
        valid = f'; valid: {p.valid_text()}' if constrained else ''
        settable = 'settable at run time' if not p.read_only else 'read-only'
        lines.append(f'  {p.name}: {p.type_name}, default {default or "(empty)"}, unit '
                     f'{p.unit or "-"}{valid}; {settable}')
        lines.append(f'      {p.description}')
    return '\n'.join(lines)


def markdown_table(table: Sequence[Param]) -> str:
    """Render the parameters as a Markdown table.

    Columns: name, type, default, unit, valid, description.
    """
    rows = ['| parameter | type | default | unit | valid | description |',
            '|---|---|---|---|---|---|']
    for p in table:
        default = '' if p.default in (None, [], ()) else repr(p.default)
        rw = '' if p.read_only else ' (settable at run time)'
        constrained = (p.choices or p.low is not None or p.high is not None
                       or p.length is not None)
        rows.append(f'| `{p.name}` | {p.type_name} | {default} | {p.unit or "–"} | '
                    f'{p.valid_text() if constrained else "–"} | {p.description}{rw} |')
    return '\n'.join(rows)
