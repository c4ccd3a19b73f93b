"""Bags with a chassis force the test writes down, for checking ``acm-report`` numbers.

:func:`make_force_bag` writes only what the report needs: ``/engine/cas`` (a
60-2 tooth wheel at constant crank speed) and ``/lab/transmitted_force``,
``force(t_s, theta_rad)`` sampled in 10 ms blocks from graph time 0. There is
no ``/acm/coil_command``: give the report ``ReportSettings(on_at_s=...)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ['make_force_bag']

_TEETH, _MISSING = 60, 2


def make_force_bag(
    path: Path,
    force: Callable[[np.ndarray, np.ndarray], np.ndarray],
    *,
    duration_s: float,
    rpm: float = 750.0,
    rate_hz: float = 20000.0,
    block_s: float = 0.01,
) -> Path:
    """Write the bag and return ``path``.

    Parameters
    ----------
    path : Path
        Bag directory to create (must not exist).
    force : callable
        ``force(t_s, theta_rad) -> N``: the chassis force at the sample times
        [s] and crank angles [rad] (arrays) [N].
    duration_s : float
        Length of the force record [s] (whole blocks).
    rpm : float
        Constant crank speed [rev/min]; the crank angle is ``2 pi rpm / 60 t``.
    rate_hz : float
        Force sample rate [Hz]; a whole number of samples per block.
    block_s : float
        Message length [s].
    """
    from acm_bag.recorder import BagRecorder
    from acm_bag.typestore import project_typestore

    store = project_typestore()
    ty = store.types
    w = rpm * 2 * math.pi / 60.0  # [rad/s]
    block_ns = round(block_s * 1e9)
    n_blocks = round(duration_s / block_s)
    nf = round(block_s * rate_hz)
    pitch = 2 * math.pi / _TEETH
    idx = np.arange(0, int(w * duration_s / pitch) + 1)
    idx = idx[(idx % _TEETH) < _TEETH - _MISSING]
    edges_ns = np.round(idx * pitch / w * 1e9).astype(np.int64)

    def header(t_ns: int, frame: str):
        return ty['std_msgs/msg/Header'](
            stamp=ty['builtin_interfaces/msg/Time'](sec=t_ns // 10**9, nanosec=t_ns % 10**9),
            frame_id=frame,
        )

    rec = BagRecorder(path, typestore=store, writer_name='test.helpers.force_bags')
    rec.open()
    rec.add_topic('/engine/cas', 'acm_msgs/msg/PulseTrain')
    rec.add_topic('/lab/transmitted_force', 'acm_msgs/msg/SampledSignal')
    try:
        for k in range(n_blocks):
            s_ns, e_ns = k * block_ns, (k + 1) * block_ns
            sel = edges_ns[(edges_ns >= s_ns) & (edges_ns < e_ns)]
            cas = ty['acm_msgs/msg/PulseTrain'](
                header=header(e_ns, 'crank_wheel'),
                sensor=0,
                teeth_per_rev=_TEETH,
                missing_teeth=_MISSING,
                timer_resolution_ns=1,
                window_start_ns=s_ns,
                window_end_ns=e_ns,
                sequence=k + 1,
                edge_time_ns=sel,
                edge_polarity=np.zeros(0, np.uint8),
            )
            rec.write(
                '/engine/cas', s_ns, bytes(store.serialize_cdr(cas, 'acm_msgs/msg/PulseTrain'))
            )
            t = (s_ns + np.arange(nf) * (1e9 / rate_hz)) * 1e-9
            sig = ty['acm_msgs/msg/SampledSignal'](
                header=header(e_ns, 'load_cell'),
                start_time_ns=s_ns,
                sample_rate_hz=rate_hz,
                sequence=k + 1,
                quantity='transmitted_force',
                unit='N',
                data=np.asarray(force(t, w * t), dtype=np.float64),
            )
            rec.write(
                '/lab/transmitted_force',
                s_ns,
                bytes(store.serialize_cdr(sig, 'acm_msgs/msg/SampledSignal')),
            )
    finally:
        rec.close()
    return path
