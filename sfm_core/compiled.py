"""The solver kernel compiled by numba, for array solves; imported only by them.

numba resolves the functions a compiled function calls through that function's module
globals, so the kernel modules (:mod:`sfm_core.equilibrium`, :mod:`sfm_core.kernel`) are
loaded a second time under private names and every function of theirs is replaced
there by its compiled version: the same source, compiled as it is, while the modules
that Python imports, which the scalar solves run, stay as they are (mypyc's build of
them, or plain Python). Compiled code is cached beside the sources
(``njit(cache=True)``), so only the first array solve after an install pays for
compilation. The array loops run their
points on all cores (``parallel=True``, numba's ``prange`` for the plain ``range``; the
kernel has no state to share), and every function but the search and the kernels is
inlined into its callers. Divisions follow IEEE rules (``error_model='numpy'``) rather
than raising: the plain kernel, held by the fuzz test never to divide by zero, needs no
check there, and the checks cost 5 % of a solve.

Where numba cannot be imported, :func:`loop` returns the kernel's own loops (mypyc's
build of them, or plain Python) after one warning: the same answers, far slower.
:func:`plain_copies` serves the tests too: the kernel as plain Python, whatever Python
imported.
"""

from __future__ import annotations

import functools
import importlib.util
import inspect
import logging
import sys
from pathlib import Path

from . import equilibrium, kernel

logger = logging.getLogger(__name__)
#: Inlined where they are called (numba's IR inlining): a batch solve runs ~20 % faster.
_INLINED = {'_named', '_halley', '_converged', 'fibre_strain', 'shape_functions',
            'curve_point', 'curve_terms', '_model_step', 'state', 'state_terms', '_record',
            '_precheck', 'slack_angle', '_taut_status', '_pull', 'volume_shape',
            '_pressure_per_length'}


def plain_copies(prefix: str) -> dict:
    """The kernel modules loaded again from their source, as plain Python.

    Under the names ``sfm_core.{prefix}_equilibrium`` and ``sfm_core.{prefix}_kernel``
    (registered: numba's cache finds a function's globals again by module name), the
    kernel's copy calling the equilibrium's copy. Returns {module: its copy}.
    """
    copies = {}
    for source in (equilibrium, kernel):
        short = source.__name__.rsplit('.', 1)[-1]
        name = f'{__package__}.{prefix}_{short}'
        # the source itself: the module Python imported may be mypyc's build of it
        spec = importlib.util.spec_from_file_location(
            name, Path(source.__file__).with_name(f'{short}.py'))
        module = importlib.util.module_from_spec(spec)
        module.__package__ = __package__
        sys.modules[name] = module
        spec.loader.exec_module(module)
        copies[source] = module
    plain_kernel, plain_equilibrium = copies[kernel], copies[equilibrium]
    for name, value in list(vars(plain_kernel).items()):
        if value is getattr(equilibrium, name, None):      # imported from equilibrium
            setattr(plain_kernel, name, getattr(plain_equilibrium, name))
    return copies


@functools.lru_cache(maxsize=None)
def _compiled_kernel():
    """The :mod:`kernel` module loaded again with every function compiled, or None."""
    try:
        import numba
    except ImportError as error:
        logger.warning('numba is not available (%s): array solves run the kernel '
                       'point by point, far slower', error)
        return None
    copies = plain_copies('_jit')
    jit_kernel, jit_equilibrium = copies[kernel], copies[equilibrium]
    jit_kernel._points = numba.prange
    compiled = {}
    for module in (jit_equilibrium, jit_kernel):
        for name, value in list(vars(module).items()):
            if inspect.isfunction(value) and value.__module__ == module.__name__:
                compiled[name] = numba.njit(
                    cache=True, error_model='numpy', parallel=name.endswith('_loop'),
                    inline='always' if name in _INLINED else 'never')(value)
                setattr(module, name, compiled[name])
    # named records by a class call (equilibrium._named), the form numba compiles
    jit_equilibrium._new_named = compiled['_named']
    # the kernel's own references to the equilibrium's functions
    for name, value in list(vars(jit_kernel).items()):
        if inspect.isfunction(value) and value.__module__ == jit_equilibrium.__name__:
            setattr(jit_kernel, name, compiled[name])
    return jit_kernel


def loop(name: str):
    """The array loop ``name`` of :mod:`kernel` (``'forward_loop'``, ...), compiled."""
    module = _compiled_kernel()
    return getattr(module if module is not None else kernel, name)
