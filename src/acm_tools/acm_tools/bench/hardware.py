"""Each hardware effect's own cost: the idle reduction with one effect of a unit on.

A drawn unit (:func:`acm_plant_sim.core.hardware.draw_unit`) is run at a steady idle in D
(750 rev/min) in the batch loop (:func:`acm_tools.loop.run_loop`) once with every effect
ideal and once per effect with that effect alone (:meth:`HardwareUnit.only`), then with
all of them; each run's firing-order reduction per 1 s frame is measured against its own
passive start as ``acm-bench control``'s long idle does
(:func:`acm_tools.bench.control.idle_frames`): median and worst frame. This is the table
"Each effect's cost" of ``docs/hardware.md``.
"""

from __future__ import annotations

import math
import time

__all__ = ['effect_costs', 'effect_values']


def effect_values(unit, effect: str) -> dict:
    """The fields (``part.field``: value) ``effect`` sets in ``unit``."""
    from acm_plant_sim.core.hardware import EFFECTS

    out = {}
    for path in EFFECTS[effect]:
        part, name = path.split('.')
        out[path] = getattr(getattr(unit, part), name)
    return out


def effect_costs(
    seconds: float = 10.0,
    *,
    seed: int = 0,
    ambient_c: float = 23.0,
    mode: str = 'flux',
    controller=None,
    effects=None,
    enable_at_s: float = 3.0,
    settle_s: float = 1.0,
    frame_s: float = 1.0,
    log=print,
) -> list[dict]:
    """The idle reduction of unit ``seed`` at ``ambient_c`` with each effect alone.

    Parameters
    ----------
    seconds : float
        How long the ACM is on [s] (from ``enable_at_s``; the frames start ``settle_s``
        after it).
    seed, ambient_c
        The unit (:func:`~acm_plant_sim.core.hardware.draw_unit`) and its ambient [degC].
    mode : str
        The drive (:func:`~acm_tools.loop.run_loop`'s ``mode``).
    controller : ControllerSettings, optional
        The controller's settings (its defaults if omitted; e.g. ``runner_sensing=False``
        to tell the sensing's share of a cost from the drive's).
    effects : iterable of str, optional
        The effects, one run each (default: every one of
        :data:`~acm_plant_sim.core.hardware.EFFECTS`).
    enable_at_s, settle_s, frame_s : float
        As :func:`acm_tools.bench.control.idle_frames` [s].
    log : callable
        Gets one line per run.

    Returns
    -------
    list of dict
        One row per run, ``'ideal'`` first and ``'all'`` last: ``effect``, ``values`` (the
        effect's fields in the unit), ``firing_db_median``, ``firing_db_worst``,
        ``worst_frame_s``, ``cost_db`` (the ideal row's median less this one's),
        ``copper_loss_w`` (mean over the frames), ``copper_c_max`` (NaN without the
        thermal effect), ``bus_min_v``, ``end_stop_steps``.
    """
    import numpy as np

    from acm_estimator.core.gain_map import load_gain_map
    from acm_estimator.node import default_gain_map_file
    from acm_plant_sim.core.engine import EngineSettings
    from acm_plant_sim.core.hardware import EFFECTS, draw_unit, ideal_unit
    from acm_tools.bench.control import idle_frames
    from acm_tools.loop import learn_tooth_table, run_loop

    eng = EngineSettings()
    kw = dict(
        engine=eng,
        gain_map=load_gain_map(default_gain_map_file()),
        tooth_table=learn_tooth_table(eng),
        mode=mode,
        controller=controller,
        enable_at_s=enable_at_s,
        duration_s=enable_at_s + seconds,
    )
    unit = draw_unit(seed, ambient_c=ambient_c)
    names = list(EFFECTS) if effects is None else list(effects)
    runs = [('ideal', ideal_unit(), {})]
    runs += [(name, unit.only({name}), effect_values(unit, name)) for name in names]
    runs.append(('all', unit, {}))
    rows: list[dict] = []
    for name, u, values in runs:
        t0 = time.monotonic()
        res = run_loop(unit=u, **kw)
        r = idle_frames(res, enable_at_s=enable_at_s, settle_s=settle_s, frame_s=frame_s)
        block_s = kw['duration_s'] / len(res.copper_loss_w)
        on = slice(round((enable_at_s + settle_s) / block_s), None)
        hot = res.copper_c[np.isfinite(res.copper_c)]
        row = {
            'effect': name,
            'values': values,
            'firing_db_median': r['firing_db_median'],
            'firing_db_worst': r['firing_db_worst'],
            'worst_frame_s': r['worst_frame_s'],
            'cost_db': (rows[0]['firing_db_median'] - r['firing_db_median']) if rows else 0.0,
            'copper_loss_w': float(np.mean(res.copper_loss_w[on])),
            'copper_c_max': float(np.max(hot)) if hot.size else math.nan,
            'bus_min_v': float(np.min(res.bus_min_v)),
            'end_stop_steps': int(res.end_stop_steps),
        }
        rows.append(row)
        log(
            f'  {unit.label} {name:18s} order median {row["firing_db_median"]:5.1f} / worst '
            f'{row["firing_db_worst"]:5.1f} dB (cost {row["cost_db"]:5.1f} dB), copper '
            f'{row["copper_loss_w"]:4.1f} W, bus >= {row["bus_min_v"]:5.2f} V '
            f'({time.monotonic() - t0:.0f} s)'
        )
    return rows
