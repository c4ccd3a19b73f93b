"""The measured frequency response of the mount: engine-side displacement to chassis force.

Pass 3 of ``acm-report``, when the bag has ``/lab/engine_displacement`` (the exciter's or
the engine's motion at the mount, the paper's LVDT): the displacement and the chassis force
are read together, the displacement interpolated onto the force's sample times, and per
ACM state (off, on) Welch averages give the H1 estimate ``F / X`` [N/m] with its coherence
(:class:`acm_tools.orders.CrossSpectrumAccumulator`). With the chassis fixed, as on the
paper's exciter rig and in ``mount_sim``, the ACM-off H1 is the mount's transfer stiffness
``K_yx`` (Eqs. 8-9), drawn beside the datasheet model's; the ACM-on H1 is what the ACM
leaves of it. Under an engine the displacement is mostly its orders, and the coherence
says where H1 can be read (near 1 at the orders, low between them); under an exciter's
broadband or swept motion it covers the band.

Memory: the displacement is kept only as far back as the oldest force block not yet
matched, a few blocks.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from acm_bag.replay import BagSource
from acm_tools.orders import CrossSpectrumAccumulator

__all__ = [
    'DISPLACEMENT_TOPIC',
    'FRF_MAX_HZ',
    'FRF_SEGMENT_S',
    'PEAK_FLOOR',
    'FrfPass',
    'model_transfer',
    'stiffness_at_peaks',
]

DISPLACEMENT_TOPIC = '/lab/engine_displacement'
FRF_SEGMENT_S = 1.0  # Welch segment: 1 Hz resolution [s]
FRF_MAX_HZ = 250.0  # highest frequency kept [Hz]
_MAX_PENDING = 100  # force blocks kept waiting for their displacement [1]
PEAK_FLOOR = 0.01  # a displacement peak: at least this part of the largest's power [1]


def model_transfer(freq_hz: np.ndarray) -> np.ndarray:
    """``|K_yx|`` of the datasheet mount (Table 2), chassis fixed [N/m]."""
    from acm_model.mount import frequency_response
    from acm_model.params import load_mount_params

    return np.abs(frequency_response(load_mount_params(), np.asarray(freq_hz, float)).kyx)


class FrfPass:
    """Reads the displacement and the force together; H1 and coherence per ACM state.

    Parameters
    ----------
    rate_hz : float
        The force's sample rate [Hz] (the common grid).
    spans : dict of str to (int, int)
        The ACM states' time spans [ns) (``SwitchOn.spans``).
    force_topic : str
        The chassis force (acm_msgs/SampledSignal) [N].
    """

    def __init__(self, rate_hz: float, spans: dict, force_topic: str) -> None:
        self.rate_hz = float(rate_hz)
        self.spans = spans
        self.force_topic = force_topic
        self.acc = {
            s: CrossSpectrumAccumulator(
                rate_hz=rate_hz,
                segment_s=FRF_SEGMENT_S,
                max_frequency_hz=min(FRF_MAX_HZ, 0.5 * rate_hz),
            )
            for s in spans
        }
        self._period_ns = 1e9 / self.rate_hz
        self._x: deque = deque()  # displacement blocks: (t_ns, x [m]), in time order
        self._x_period_ns: float | None = None
        self._pending: deque = deque()  # force blocks waiting for the displacement
        self._next_ns: float | None = None  # start of a force block that continues [ns]
        self.blocks = 0  # force blocks matched with a displacement

    def run(self, src: BagSource) -> None:
        """Read both topics of ``src`` in bag order."""
        for msg in src.messages([DISPLACEMENT_TOPIC, self.force_topic]):
            m = src.decode(msg)
            data = np.asarray(m.data, dtype=float)
            if not data.size or not m.sample_rate_hz > 0:
                continue
            period = 1e9 / float(m.sample_rate_hz)
            t = int(m.start_time_ns) + np.arange(data.size) * period
            if msg.topic == DISPLACEMENT_TOPIC:
                self._x_period_ns = period
                self._x.append((t, data))
            else:
                self._pending.append((t, data))
                if len(self._pending) > _MAX_PENDING:  # the displacement stopped or lags
                    self._pending.popleft()
                    self._break()
            self._drain()
        # The force's last samples may lie beyond the displacement's last one (a slower
        # rate ends its block earlier): what it covers counts.
        if self._pending and self._x:
            t, f = self._pending.popleft()
            keep = t <= self._x[-1][0][-1]
            if keep.any():
                self._pending.appendleft((t[keep], f[keep]))
                self._drain()

    def _covered(self, t_end: float) -> bool:
        return bool(self._x) and self._x[-1][0][-1] >= t_end

    def _drain(self) -> None:
        while self._pending and self._covered(self._pending[0][0][-1]):
            t, f = self._pending.popleft()
            # Displacement blocks before this force block are no longer needed, but the
            # one just before it is kept for the interpolation at its start.
            while len(self._x) > 1 and self._x[1][0][0] <= t[0]:
                self._x.popleft()
            xt = np.concatenate([b[0] for b in self._x])
            xv = np.concatenate([b[1] for b in self._x])
            # The displacement must cover the block without a gap of its own.
            inside = (xt >= t[0] - self._x_period_ns) & (xt <= t[-1] + self._x_period_ns)
            gaps = np.diff(xt[inside]) > 1.5 * self._x_period_ns
            if xt[0] > t[0] or gaps.any():
                self._break()
                continue
            self._add(t, np.interp(t, xt, xv), f)

    def _break(self) -> None:
        for acc in self.acc.values():
            acc.break_()
        self._next_ns = None

    def _add(self, t: np.ndarray, x: np.ndarray, f: np.ndarray) -> None:
        if self._next_ns is not None and abs(t[0] - self._next_ns) > 0.5 * self._period_ns:
            self._break()  # a gap in the force
        self._next_ns = t[-1] + self._period_ns
        self.blocks += 1
        for s, (a, b) in self.spans.items():
            sel = (t >= a) & (t < b)
            if not sel.any():
                continue
            acc = self.acc[s]
            if not sel[0]:
                acc.break_()  # the state begins inside this block
            acc.add(x[sel], f[sel])
            if not sel[-1]:
                acc.break_()  # ... or ends inside it

    def curves(self) -> dict:
        """``{'frequencies_hz', 'model_n_per_m', state: (H1 [N/m], coherence, segments)}``."""
        some = next(iter(self.acc.values()))
        out: dict = {
            'frequencies_hz': some.frequencies_hz,
            'model_n_per_m': model_transfer(some.frequencies_hz),
        }
        for s, acc in self.acc.items():
            out[s] = (acc.h1, acc.coherence, acc.segments)
        out['sxx'] = {s: acc.sxx for s, acc in self.acc.items()}
        return out


def stiffness_at_peaks(curves: dict, floor: float = PEAK_FLOOR) -> list[dict]:
    """The measured stiffness off and on where the displacement has its peaks.

    A bin is a peak of a state's displacement when its auto-spectrum is a local maximum
    at ``floor`` or more of that state's largest; the rows are the bins that are peaks of
    both states (an exciter's steps, an engine's orders): frequency [Hz], ``|H1|`` off and
    on [N/m], their ratio (the dynamic stiffness on / off, the paper's Fig. 17) and the
    coherence of each.
    """
    if not (curves.get('off', (0, 0, 0))[2] and curves.get('on', (0, 0, 0))[2]):
        return []
    freqs = curves['frequencies_hz']
    peaks = []
    for s in ('off', 'on'):
        p = np.asarray(curves['sxx'][s], float)
        top = float(np.max(p)) if p.size else 0.0
        left = np.r_[-np.inf, p[:-1]]
        right = np.r_[p[1:], -np.inf]
        peaks.append((p >= left) & (p > right) & (p >= floor * top) & (top > 0))
    rows = []
    for k in np.flatnonzero(peaks[0] & peaks[1]):
        off, on = curves['off'][0][k], curves['on'][0][k]
        rows.append(
            {
                'frequency_hz': float(freqs[k]),
                'off_n_per_m': float(abs(off)),
                'on_n_per_m': float(abs(on)),
                'ratio': float(abs(on) / abs(off)) if abs(off) > 0 else float('nan'),
                'coherence_off': float(curves['off'][1][k]),
                'coherence_on': float(curves['on'][1][k]),
            }
        )
    return rows
