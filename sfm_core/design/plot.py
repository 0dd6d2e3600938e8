"""Figures of the design tool (optional: ``pip install .[plot]`` brings matplotlib).

Imported only when a figure is asked for; the rest of sfm_core never imports matplotlib.
Every figure is written to a PNG file with labelled axes (units), a legend and, where it
matters, the strain limit. The curves of the model honour its statuses: the states that
pull are drawn (those past the rubber's strain limit marked x), the others left out, and
the legend names what was left out (docs/model.md, "Statuses in tables and figures").
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from .curves import Characteristic, Sweep, characteristic, mckibben_forces, sweep
from ..params import MuscleParameters
from ..results import Status

BAR = 1e5
#: The states whose pull the figures draw; the others are left out (the legend says so).
_PULLING = (Status.OK, Status.STRAIN_LIMIT)


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise ValueError('plots need matplotlib: pip install ".[plot]"') from None
    matplotlib.use('Agg')              # files only: no display needed, in CI neither
    import matplotlib.pyplot as plt
    return plt


def _save(figure, path) -> Path:
    path = Path(path)              # its folder exists: the CLI checked it before any work
    figure.tight_layout()
    # 'tight': the legend below the axes (see _legend) is part of the picture
    figure.savefig(path, dpi=110, bbox_inches='tight')
    _pyplot().close(figure)
    return path


def _legend(axes, *others, columns=2):
    """One legend for ``axes`` and ``others`` (a twin), below the plot: clear of the data."""
    handles, labels = axes.get_legend_handles_labels()
    for other in others:
        more_handles, more_labels = other.get_legend_handles_labels()
        handles, labels = handles + more_handles, labels + more_labels
    axes.legend(handles, labels, loc='upper center', bbox_to_anchor=(0.5, -0.15),
                ncols=columns, fontsize='small', frameon=False)


def _pulling(force, status=None):
    """Forces of the states that pull (F > 0): like the paper's figures, no pushing.

    With ``status``, only those of ``ok`` and ``strain_limit`` states: a state whose
    fibres would break, or that has no equilibrium, is left out (a gap in its curve).
    """
    force = np.asarray(force, dtype=float)
    if status is not None:
        force = np.where(np.isin(status, _PULLING), force, np.nan)
    return np.where(force > 0, force, np.nan)


def _curve(axes, x, force, status, *style, **options):
    """One curve of the states that pull; those past the rubber's strain limit marked x."""
    line, = axes.plot(x, _pulling(force, status), *style, **options)
    beyond = np.asarray(status) == Status.STRAIN_LIMIT
    if beyond.any():
        axes.plot(np.asarray(x)[beyond], np.asarray(force)[beyond], 'x', markersize=4,
                  color=line.get_color())
    return line


def _status_legend(axes, *statuses) -> None:
    """Legend entries for the marks and the gaps of curves of these ``statuses``."""
    codes = np.concatenate([np.ravel(np.asarray(s, dtype=int)) for s in statuses])
    if (codes == Status.STRAIN_LIMIT).any():
        axes.plot([], [], 'x', color='black', markersize=4,
                  label="x: past the rubber's strain limit (strain_limit)")
    left_out = sorted({Status(int(c)).label for c in codes if c not in _PULLING})
    if left_out:
        axes.plot([], [], ' ', label=f'not drawn: {", ".join(left_out)}')


def plot_force_vs_contraction(result: Characteristic, path, title='') -> Path:
    """Fig. 4: pulling force vs contraction ratio, one curve per pressure."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(6.4, 4.4))
    for pressure, force, status in zip(result.pressure, result.force, result.status):
        _curve(axes, 100 * result.contraction, force, status,
               label=f'p = {pressure / BAR:g} bar')
    _status_legend(axes, result.status)
    axes.set(xlabel='contraction ratio Δl [%]', ylabel='pulling force F [N]',
             title=title or 'Pulling force vs contraction ratio')
    axes.grid(True, alpha=0.3)
    _legend(axes, columns=4)
    return _save(figure, path)


def plot_force_vs_pressure(result: Characteristic, path, title='') -> Path:
    """Fig. 7: pulling force vs pressure, one curve per contraction, thresholds marked."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(6.4, 4.4))
    for index, contraction in enumerate(result.contraction):
        line = _curve(axes, result.pressure / BAR, result.force[:, index],
                      result.status[:, index], label=f'Δl = {100 * contraction:g} %')
        threshold = result.threshold_pressure[index]
        if np.isfinite(threshold):
            axes.plot([threshold / BAR], [0.0], 'o', color=line.get_color())
    _status_legend(axes, result.status)
    axes.set(xlabel='supply pressure p [bar]', ylabel='pulling force F [N]',
             title=title or 'Pulling force vs pressure (dots: threshold pressures)')
    axes.grid(True, alpha=0.3)
    _legend(axes, columns=5)
    return _save(figure, path)


def plot_sweep(result: Sweep, path, title='', strain=True) -> Path:
    """Figs. 8-11: force (and strain, with its limit) vs initial length or radius."""
    plt = _pyplot()
    figure, force_axes = plt.subplots(figsize=(6.4, 4.4))
    strain_axes = force_axes.twinx() if strain else None
    x = 1000 * result.values
    for i, pressure in enumerate(result.pressure):
        for j, contraction in enumerate(result.contraction):
            label = f'p = {pressure / BAR:g} bar, Δl = {100 * contraction:g} %'
            status = result.status[:, i, j]
            line = _curve(force_axes, x, result.force[:, i, j], status, label=label)
            if strain_axes is not None:
                # the strain of the states drawn: a broken fibre's strain is no design's
                strain = np.where(np.isin(status, _PULLING), result.max_strain[:, i, j], np.nan)
                strain_axes.plot(x, 100 * strain, '--', color=line.get_color())
    _status_legend(force_axes, result.status)
    if strain_axes is not None:
        strain_axes.axhline(100 * result.strain_limit, color='red', linewidth=1,
                            label=f'strain limit {100 * result.strain_limit:g} %')
        strain_axes.set_ylabel('maximum hoop strain [%] (dashed)')
    name = 'initial length l0' if result.parameter == 'initial_length' \
        else 'initial radius ri = r0'
    force_axes.set(xlabel=f'{name} [mm]', ylabel='pulling force F [N]',
                   title=title or f'Pulling force vs {name}')
    force_axes.grid(True, alpha=0.3)
    _legend(force_axes, *([strain_axes] if strain_axes is not None else []))
    return _save(figure, path)


def plot_sweep_panels(result: Sweep, path, title='') -> Path:
    """A sweep with one panel per pressure, each on its own force scale (Fig. 8).

    The low-pressure curve's maximum is what the paper points out; on a shared scale
    the high-pressure curves would flatten it.
    """
    plt = _pyplot()
    figure, panels = plt.subplots(1, result.pressure.size, figsize=(3.2 * result.pressure.size,
                                                                    3.6), squeeze=False)
    x = 1000 * result.values
    for axes, i in zip(panels[0], range(result.pressure.size)):
        force = _pulling(result.force[:, i, 0], result.status[:, i, 0])
        _curve(axes, x, result.force[:, i, 0], result.status[:, i, 0])
        if np.isfinite(force).any():
            best = int(np.nanargmax(force))
            axes.plot([x[best]], [force[best]], 'o', label=f'max at {x[best]:.0f} mm')
        _status_legend(axes, result.status[:, i, 0])
        axes.set(xlabel='initial length l0 [mm]', ylabel='pulling force F [N]',
                 title=f'p = {result.pressure[i] / BAR:g} bar')
        axes.grid(True, alpha=0.3)
        axes.legend(fontsize='small')
    figure.suptitle(title or 'Pulling force vs initial length')
    return _save(figure, path)


def plot_mckibben(params: MuscleParameters, pressures, contractions, path,
                  braid_angle, correction=1.0) -> Path:
    """The straight-fibres muscle beside McKibben muscles, in two views.

    Dotted: of the same rest radius; dashed: of the same inflated radius at each point.
    """
    plt = _pyplot()
    result = characteristic(params, pressures, contractions)
    figure, axes = plt.subplots(figsize=(6.4, 4.4))
    for i, (pressure, force) in enumerate(zip(result.pressure, result.force)):
        status = result.status[i]
        line = _curve(axes, 100 * result.contraction, force, status,
                      label=f'straight fibres, {pressure / BAR:g} bar')
        views = np.array([mckibben_forces(pressure, c, r, params.end_cap_radius, braid_angle,
                                          correction)
                          for c, r in zip(result.contraction, result.max_radius[i])])
        # the same inflated radius: only of a barrel the figure draws
        views[:, 1] = np.where(np.isin(status, _PULLING), views[:, 1], np.nan)
        axes.plot(100 * result.contraction, _pulling(views[:, 0]), ':',
                  color=line.get_color(),
                  label=f'McKibben same rest radius, {pressure / BAR:g} bar')
        axes.plot(100 * result.contraction, _pulling(views[:, 1]), '--',
                  color=line.get_color(), label=f'McKibben same inflated radius, '
                                                f'{pressure / BAR:g} bar')
    _status_legend(axes, result.status)
    model = 'Tondu-Lopez' if correction != 1.0 else 'Chou-Hannaford'
    axes.set(xlabel='contraction ratio Δl [%]', ylabel='pulling force F [N]',
             title=f'Straight fibres vs McKibben ({model}, r0 = '
                   f'{1000 * params.end_cap_radius:g} mm, braid {np.degrees(braid_angle):g}°)')
    axes.grid(True, alpha=0.3)
    _legend(axes, columns=1)
    return _save(figure, path)


def paper_figures(params: MuscleParameters, out_dir,
                  progress: Callable[[str], None] | None = None) -> list[Path]:
    """The paper's Figs. 4 and 7-11 from the model, as PNG files in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(exist_ok=True)       # the folder asked for, not its parents
    written = []

    def note(name):
        if progress:
            progress(name)

    contractions = np.linspace(0.0, 0.2, 81)
    pressures = np.array([1, 2, 3, 4]) * BAR
    note('fig4')
    written.append(plot_force_vs_contraction(
        characteristic(params, pressures, contractions), out / 'fig4_force_vs_contraction.png',
        'Fig. 4: pulling force vs contraction ratio'))
    note('fig7')
    written.append(plot_force_vs_pressure(
        characteristic(params, np.linspace(0.0, 5.0, 101) * BAR,
                       [0.0, 0.025, 0.05, 0.075, 0.10]), out / 'fig7_force_vs_pressure.png',
        'Fig. 7: pulling force vs pressure at 0-10 % contraction'))
    round_muscle = params.replace(chamber_radius=0.007, end_cap_radius=0.007)
    lengths = np.linspace(0.03, 0.30, 55)
    note('fig8')
    written.append(plot_sweep_panels(
        sweep(round_muscle, 'initial_length', lengths, np.array([0.2, 0.5, 1.0, 2.0]) * BAR,
              [0.0]), out / 'fig8_force_vs_initial_length.png',
        'Fig. 8: force vs initial length (ri = r0 = 7 mm, 0 %)'))
    note('fig9')
    written.append(plot_sweep(
        sweep(round_muscle, 'initial_length', lengths, [1.0 * BAR], [0.0, 0.05, 0.10]),
        out / 'fig9_strain_vs_initial_length.png',
        'Fig. 9: force and strain vs initial length (7 mm, 1 bar)'))
    radii = np.linspace(0.002, 0.12, 60)
    note('fig10')
    written.append(plot_sweep(
        sweep(params, 'radius', radii, [1.0 * BAR], [0.0, 0.05, 0.10]),
        out / 'fig10_strain_vs_radius.png',
        'Fig. 10: force and strain vs initial radius (l0 = 0.1 m, 1 bar)'))
    note('fig11')
    written.append(plot_sweep(
        sweep(params, 'radius', radii, np.array([0.2, 0.5, 1.0, 2.0]) * BAR, [0.0]),
        out / 'fig11_force_vs_radius.png',
        'Fig. 11: force vs initial radius (l0 = 0.1 m, 0 %)', strain=False))
    return written


def plot_joint_map(angles, torque, stiffness, pressures, path, title='') -> Path:
    """The joint's torque and stiffness over its angle range at two fixed pressures."""
    plt = _pyplot()
    figure, torque_axes = plt.subplots(figsize=(6.4, 4.4))
    stiffness_axes = torque_axes.twinx()
    degrees = np.degrees(angles)
    torque_axes.plot(degrees, torque, label='torque τ')
    stiffness_axes.plot(degrees, stiffness, '--', color='C1', label='stiffness K (dashed)')
    torque_axes.axhline(0.0, color='grey', linewidth=0.8)
    flexor, extensor = pressures
    torque_axes.set(xlabel='joint angle θ [deg] (+ in flexion)', ylabel='torque τ [N m]',
                    title=title or f'Joint at {flexor / BAR:g} bar (flexor), '
                                   f'{extensor / BAR:g} bar (extensor)')
    stiffness_axes.set_ylabel('stiffness K [N m/rad]')
    torque_axes.grid(True, alpha=0.3)
    _legend(torque_axes, stiffness_axes)
    return _save(figure, path)


def plot_joint_region(regions, path, title='') -> Path:
    """The reachable (torque, stiffness) regions of :func:`sfm_core.joint.reachable_region`."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(6.4, 4.4))
    for region in regions:
        fill = axes.fill_between(region.torque, region.min_stiffness, region.max_stiffness,
                                 alpha=0.35, label=f'θ = {np.degrees(region.angle):.3g} deg')
        colour = fill.get_facecolor()[0][:3]
        axes.plot(region.torque, region.min_stiffness, color=colour, linewidth=1)
        axes.plot(region.torque, region.max_stiffness, color=colour, linewidth=1)
    axes.set(xlabel='torque τ [N m] (+ in flexion)', ylabel='stiffness K [N m/rad]',
             title=title or 'Reachable torque and stiffness (pressures up to the bound)')
    axes.grid(True, alpha=0.3)
    _legend(axes, columns=3)
    return _save(figure, path)


def plot_trace(trace, path, title='') -> Path:
    """A simulation's time series (:class:`sfm_core.plant.simulation.Trace`): four panels.

    The chambers' gauge pressures [bar] (and their supply tubes', dashed, where the
    plant has tubes), the pulls [N], the lengths [mm] and the mass flows into the
    chambers [g/s] over time [s], one line per chamber.
    """
    plt = _pyplot()
    figure, panels = plt.subplots(4, 1, figsize=(7.0, 8.0), sharex=True)
    series = [(trace.pressure / BAR, 'gauge pressure [bar]'), (trace.force, 'pull [N]'),
              (trace.length * 1e3, 'length [mm]'), (trace.mass_flow * 1e3, 'mass flow [g/s]')]
    names = ['muscle'] if trace.pressure.shape[1] == 1 else ['flexor', 'extensor']
    for axes, (values, label) in zip(panels, series):
        for column, name in enumerate(names):
            axes.plot(trace.time, values[:, column], label=name)
        if axes is panels[0] and getattr(trace, 'tube_pressure', None) is not None:
            for column, name in enumerate(names):
                axes.plot(trace.time, trace.tube_pressure[:, column] / BAR, '--',
                          label=f"{name}'s supply tube")
            axes.legend(loc='lower right', fontsize='small', frameon=False)
        axes.set_ylabel(label)
        axes.grid(True, alpha=0.3)
    panels[-1].set_xlabel('time [s]')
    if len(names) > 1:
        _legend(panels[-1])
    if title:
        panels[0].set_title(title)
    return _save(figure, path)
