"""The node's start-up arguments, checked before rcl applies them.

rcl applies ``--params-file`` and ``-p`` itself, but a file it cannot read ends in a
traceback, and a key no node declares, or a section keyed for another namespace, is
ignored in silence: a calibrated file with one typo would leave the prototype's value
in force. :func:`check_arguments` refuses all of these with one line that names the
file, the key and the problem.
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any, Callable, Mapping, NamedTuple, Sequence

import yaml

from sfm_core.params import RosYamlLoader, file_type_error, flattened, parse_value


class StartupError(Exception):
    """An argument the node refuses to start with (its message is the one FATAL line)."""


class Schema(NamedTuple):
    """A node's parameters as the start-up check sees them."""

    types: Mapping[str, type]   # every declared name (nested ones as 'flexor.name'), type
    required: Sequence[str]     # the names a parameter file must give
    build: Callable[[Mapping[str, Any]], Any]   # the model from them; ValueError if invalid


def check_arguments(argv, node_name: str, schema: Schema) -> None:
    """Check the ROS arguments of ``argv`` that set the node's parameters.

    Parameters
    ----------
    argv : sequence of str
        The process arguments (``--ros-args`` and what follows).
    node_name : str
        The node's name, as the parameter files key it.
    schema : Schema
        The node's parameters, their types, and how its model is built from them.

    Raises
    ------
    StartupError
        For a missing, unreadable or malformed file, a section rcl would not apply to
        this node, an undeclared name (with the nearest declared one), a value of the
        wrong type, a file that lacks a model parameter, or a set the core refuses.
    """
    files, overrides, namespace = _parameter_arguments(list(argv))
    values: dict[str, tuple[Any, str]] = {}          # name -> (value, where it was set)
    for path in files:
        for name, value in _file_section(path, node_name, namespace).items():
            values[name] = value, str(path)
    for name, value in overrides:
        values[name] = value, f'-p {name}:={value}'
    for name, (value, where) in values.items():
        _check_value(name, value, where, schema.types)
    if files:
        where = ', '.join(str(f) for f in files)
        missing = [name for name in schema.required if name not in values]
        if missing:
            raise StartupError(f'{where}: missing {", ".join(missing)} (a parameter file '
                               'gives every model parameter, so that none is left at the '
                               'prototype\'s value by mistake)')
        try:
            schema.build({name: value for name, (value, _) in values.items()})
        except ValueError as error:
            raise StartupError(f'{where}: {error}') from None


def _parameter_arguments(argv):
    """``(files, [(name, value)], namespace)`` from the ROS arguments, in their order."""
    if '--ros-args' not in argv:
        return [], [], '/'
    arguments = argv[argv.index('--ros-args') + 1:]
    if '--' in arguments:
        arguments = arguments[:arguments.index('--')]
    files, overrides, namespace = [], [], '/'
    for index, flag in enumerate(arguments):
        if flag not in ('--params-file', '-p', '--param', '-r', '--remap'):
            continue
        if index + 1 >= len(arguments) or arguments[index + 1].startswith('-'):
            raise StartupError(f'{flag} needs an argument')
        argument = arguments[index + 1]
        if flag == '--params-file':
            files.append(Path(argument))
        elif flag in ('-p', '--param'):
            name, sep, text = argument.partition(':=')
            if not sep or not name:
                raise StartupError(f'{flag} {argument}: expected name:=value')
            overrides.append((name, parse_value(text)))
        elif argument.startswith('__ns:='):
            namespace = argument.partition(':=')[2]
    return files, overrides, namespace


def _file_section(path: Path, node_name: str, namespace: str) -> dict:
    """The parameters of the sections of ``path`` that rcl applies to the node."""
    if not path.exists():
        raise StartupError(f'parameter file {path} does not exist')
    if path.is_dir():
        raise StartupError(f'parameter file {path} is a directory, not a file')
    try:
        document = yaml.load(path.read_text(), Loader=RosYamlLoader)
    except OSError as error:
        raise StartupError(f'cannot read parameter file {path}: {error.strerror}') from None
    except UnicodeDecodeError as error:
        raise StartupError(f'cannot read parameter file {path}: not UTF-8 text '
                           f'(byte {error.start})') from None
    except yaml.YAMLError as error:
        where = getattr(error, 'problem_mark', None)
        line = f' at line {where.line + 1}' if where is not None else ''
        raise StartupError(f'parameter file {path} is not valid YAML{line}: '
                           f'{getattr(error, "problem", error)}') from None
    if not isinstance(document, dict):
        raise StartupError(f'{path}: expected a mapping of node names to '
                           '"ros__parameters:" sections')
    full_name = f'{namespace.rstrip("/")}/{node_name}'
    values = {}
    for key, section in document.items():
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'),
                                                           dict):
            raise StartupError(f'{path}: section {key!r} has no "ros__parameters:" mapping')
        key = str(key)
        if key == node_name and namespace != '/':
            raise StartupError(
                f'{path}: section {key!r} applies only to a node outside any namespace, '
                f'and this one is {full_name}: key it "/**/{node_name}"')
        if key in (node_name, full_name, '/**', f'/**/{node_name}'):
            values.update(flattened(section['ros__parameters']))
    if not values:
        raise StartupError(f'{path}: no section for {full_name} '
                           f'(expected "/**/{node_name}: ros__parameters: ...")')
    return values


def _check_value(name: str, value: Any, where: str, declared: Mapping[str, type]) -> None:
    kind = declared.get(name)
    if kind is None:
        nearest = difflib.get_close_matches(name, declared, n=1)
        hint = f' (did you mean {nearest[0]!r}?)' if nearest else ''
        raise StartupError(f'{where}: unknown parameter {name!r}{hint}; '
                           f'declared: {", ".join(declared)}')
    error = file_type_error(name, value, kind)
    if error:
        raise StartupError(f'{where}: {error}')
