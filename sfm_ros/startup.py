"""The node's start-up arguments, checked before rcl applies them.

rcl applies ``--params-file`` and ``-p`` itself, but a file it cannot read ends in a
traceback, and a key no node declares, or a section keyed for another namespace, is
ignored in silence: a calibrated file with one typo would leave the prototype's value
in force. :func:`check_arguments` refuses all of these with one line that names the
file, the key and the problem, by the rule of :mod:`sfm_core.parameter_file` (the one
``sfm --params`` and the library's loaders judge a file by).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sfm_core.parameter_file import (FileSchema, ParameterFileError, build_model,
                                     check_value, file_values)
from sfm_core.params import parse_value


class StartupError(Exception):
    """An argument the node refuses to start with (its message is the one FATAL line)."""


def check_arguments(argv, schema: FileSchema) -> None:
    """Check the ROS arguments of ``argv`` that set the node's parameters.

    Parameters
    ----------
    argv : sequence of str
        The process arguments (``--ros-args`` and what follows).
    schema : FileSchema
        The node's parameters, their types, and how its model is built from them.

    Raises
    ------
    StartupError
        For a missing, unreadable or malformed file, a section rcl would not apply to
        this node, an undeclared name (with the nearest declared one), a value of the
        wrong type, a file that lacks a model parameter, or a set the core refuses.
    """
    try:
        files, overrides, namespace = _parameter_arguments(list(argv))
        values: dict[str, tuple[Any, str]] = {}          # name -> (value, where it was set)
        for path in files:
            for name, value in file_values(path, schema.node_name, namespace).items():
                values[name] = value, str(path)
        for name, value in overrides:
            values[name] = value, f'-p {name}:={value}'
        for name, (value, where) in values.items():
            check_value(name, value, where, schema)
        if files:
            build_model({name: value for name, (value, _) in values.items()},
                        ', '.join(str(f) for f in files), schema)
    except ParameterFileError as error:
        raise StartupError(str(error)) from None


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
