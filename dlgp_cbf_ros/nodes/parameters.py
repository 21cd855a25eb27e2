"""Parameter tables: :class:`ParamSpec`, their declaration, reading and Markdown rendering.

Every node describes its parameters once, as a tuple of :class:`ParamSpec`; the same table declares
them (with ``ParameterDescriptor`` ranges), prints ``--help`` and feeds the README tables.
"""

from dataclasses import dataclass

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default, description, optional inclusive range and unit."""

    name: str
    default: object
    description: str
    low: float = None
    high: float = None
    choices: tuple = ()
    unit: str = ''

    def descriptor(self):
        """Build the ``ParameterDescriptor`` (with a range when one is given)."""
        text = self.description + (f' [{self.unit}]' if self.unit else '')
        if self.choices:
            text += ' (one of: ' + ', '.join(str(c) for c in self.choices) + ')'
        descriptor = ParameterDescriptor(description=text)
        if self.low is not None and self.high is not None and not isinstance(self.default, bool):
            if isinstance(self.default, int):
                descriptor.integer_range = [
                    IntegerRange(from_value=int(self.low), to_value=int(self.high), step=1)]
            elif isinstance(self.default, float):
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=float(self.low), to_value=float(self.high),
                                       step=0.0)]
        return descriptor


class Params:
    """Read-only attribute view of declared parameter values."""

    def __init__(self, values):
        self.__dict__.update(values)

    def as_dict(self):
        """Return the values as a plain dict."""
        return dict(self.__dict__)


def declare_specs(node, specs):
    """Declare every spec on ``node`` with its descriptor (rclpy enforces the number ranges)."""
    for spec in specs:
        node.declare_parameter(spec.name, spec.default, spec.descriptor())


def read_parameters(node, specs):
    """Return the current values of the declared ``specs``.

    Raises
    ------
    ValueError
        If a string parameter is not one of its ``choices``.
    """
    values = {}
    for spec in specs:
        value = node.get_parameter(spec.name).value
        if spec.choices and value not in spec.choices:
            raise ValueError(f'parameter {spec.name}={value!r} must be one of {spec.choices}')
        values[spec.name] = value
    return Params(values)


def declare_parameters(node, specs):
    """Declare every spec on ``node`` and return the resulting values (see read_parameters)."""
    declare_specs(node, specs)
    return read_parameters(node, specs)


def format_parameter_table(specs):
    """Render specs as a Markdown table (used by ``--help`` and the README)."""
    lines = ['| parameter | default | range | unit | meaning |', '|---|---|---|---|---|']
    for spec in specs:
        if spec.choices:
            allowed = ' / '.join(str(c) for c in spec.choices)
        elif spec.low is not None:
            allowed = f'[{spec.low}, {spec.high}]'
        else:
            allowed = ''
        lines.append(f'| `{spec.name}` | `{spec.default!r}` | {allowed} | {spec.unit} | '
                     f'{spec.description} |')
    return '\n'.join(lines)
