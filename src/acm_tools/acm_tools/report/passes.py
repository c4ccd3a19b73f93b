"""The two streaming passes of ``acm-report`` over a bag.

Pass 1 (:func:`read_small_topics`) reads the small topics: the crank speed
from ``/engine/cas`` (else ``/acm/harmonic``), the estimated firing harmonic,
the first enabled ``/acm/coil_command`` and the extent of the force. Pass 2
(:class:`ForcePass`) feeds the force block by block to the frame trackers,
the off/on spectra and 1/3-octave accumulators and the time-plot curves;
memory does not grow with the bag beyond a few numbers per block.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from acm_bag.errors import BagError, MissingTopicError
from acm_bag.replay import BagSource
from acm_tools.orders import (
    CampbellAccumulator,
    CrankSpeedTracker,
    OrderTracker,
    SpectrumAccumulator,
    firing_order,
)
from acm_tools.report.bands import third_octave_edges_hz
from acm_tools.report.model import (
    CAS_TOPIC,
    COMMAND_TOPIC,
    DIAGNOSTICS_TOPIC,
    HARMONIC_TOPIC,
    THIRD_OCTAVE_CENTRES_HZ,
    ReportSettings,
)

__all__ = ['BagContext', 'Envelope', 'ForcePass', 'SwitchOn', 'read_small_topics', 'switch_on']

_ENVELOPE_POINTS = 3000  # buckets of the min/max envelope of the time plot [1]
_CAMPBELL_FRAME_S = 0.2  # frame of the Campbell diagram: 5 Hz resolution [s]
_CAMPBELL_ORDERS = 8.0  # its frequency axis reaches this order at the top speed [1]
_ZOOM_S = 0.25  # half width of the full-resolution zoom on the switch-on [s]


# -- pass 1: the small topics ----------------------------------------------------------------
@dataclass
class BagContext:
    """What pass 1 finds: crank speed, harmonic estimates, switch-on, extent of the force."""

    speed_t: np.ndarray  # crank-speed sample times [ns]
    speed_rpm: np.ndarray  # crank speed [rev/min]
    speed_source: str  # 'engine/cas' or 'acm/harmonic'
    # /acm/harmonic's firing harmonic (None without): t [ns], crank angle [rad],
    # speed [rad/s], amplitude [N], phase [rad].
    ref: tuple | None
    t_on_cmd: int | None  # start_time_ns of the first enabled /acm/coil_command [ns]
    force_start_ns: int
    force_end_ns: int
    rate_hz: float  # force sample rate [Hz]
    #: The simulated hardware mount_sim said it ran (its /diagnostics), None if not said.
    hardware: str | None = None
    #: The controller's configuration (its /diagnostics), None if not said.
    controller: str | None = None
    #: Every order /acm/harmonic estimates: its reference rows as ``ref`` (the firing
    #: order's is ``ref``).
    refs: dict = field(default_factory=dict)


def _check_topics(src: BagSource, force_topic: str) -> None:
    """Raise for a missing force or crank speed topic, or a topic of the wrong type."""
    src.require([force_topic], why='the chassis force is what the report is about')
    src.require_type(force_topic, 'acm_msgs/msg/SampledSignal')
    have_cas = CAS_TOPIC in src.topics
    have_h = HARMONIC_TOPIC in src.topics
    if not (have_cas or have_h):
        raise MissingTopicError(
            f'{src.path}: neither {CAS_TOPIC} nor {HARMONIC_TOPIC} in the '
            f'bag, so the firing frequency is unknown'
        )
    if have_cas:
        src.require_type(CAS_TOPIC, 'acm_msgs/msg/PulseTrain')
    if have_h:
        src.require_type(HARMONIC_TOPIC, 'acm_msgs/msg/HarmonicEstimate')
    if COMMAND_TOPIC in src.topics:
        src.require_type(COMMAND_TOPIC, 'acm_msgs/msg/CoilCommand')


class _SmallTopics:
    """Collects pass 1's decoded messages: crank speed, firing harmonic, switch-on."""

    def __init__(self, order: float) -> None:
        self.order = order
        self.tracker: CrankSpeedTracker | None = None
        self.cas_t: list[int] = []
        self.cas_rpm: list[float] = []
        self.h_rows: dict[float, list[tuple]] = {}  # per estimated order
        self.t_on_cmd: int | None = None
        self.hardware: str | None = None
        self.controller: str | None = None

    def add(self, topic: str, m) -> None:
        if topic == DIAGNOSTICS_TOPIC:
            for st in m.status:
                if st.hardware_id == 'acm_mount':
                    said = [kv.value for kv in st.values if kv.key == 'hardware']
                    self.hardware = said[-1] if said else self.hardware
                said = [kv.value for kv in st.values if kv.key == 'configuration']
                self.controller = said[-1] if said else self.controller
        elif topic == CAS_TOPIC:
            self._cas(m)
        elif topic == HARMONIC_TOPIC:
            self._harmonic(m)
        elif topic == COMMAND_TOPIC and m.enable:
            t = int(m.start_time_ns)
            self.t_on_cmd = t if self.t_on_cmd is None else min(self.t_on_cmd, t)

    def _cas(self, m) -> None:
        if self.tracker is None:
            self.tracker = CrankSpeedTracker(
                teeth_per_rev=int(m.teeth_per_rev) or 60, missing_teeth=int(m.missing_teeth)
            )
        got = self.tracker.update(m.edge_time_ns)
        if got is not None:
            self.cas_t.append(got[0])
            self.cas_rpm.append(got[1])

    def _harmonic(self, m) -> None:
        if not m.valid:
            return
        t = int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)
        for i, k in enumerate(np.asarray(m.order, dtype=float)):
            if i >= min(len(m.amplitude_n), len(m.phase_rad)):
                break
            key = self.order if abs(k - self.order) < 1e-6 else round(float(k), 6)
            self.h_rows.setdefault(key, []).append(
                (
                    t,
                    float(m.crank_angle_rad),
                    float(m.engine_speed_rad_s),
                    float(m.amplitude_n[i]),
                    float(m.phase_rad[i]),
                    float(m.engine_speed_rpm),
                )
            )

    def harmonic(self, order: float | None = None) -> np.ndarray | None:
        """The rows of ``order`` (default the firing order) sorted by time, None without."""
        rows = self.h_rows.get(self.order if order is None else order)
        if not rows:
            return None
        h = np.array(rows, dtype=float)
        return h[np.argsort(h[:, 0], kind='stable')]

    def references(self) -> dict:
        """Per estimated order: ``(t_ns, angle_rad, speed_rad_s, amplitude_n, phase_rad)``."""
        out = {}
        for k in sorted(self.h_rows):
            h = self.harmonic(k)
            out[k] = (h[:, 0].astype(np.int64), h[:, 1], h[:, 2], h[:, 3], h[:, 4])
        return out


def _force_extent(src: BagSource, topic: str, first_force, last_force) -> tuple[int, int, float]:
    """``(start_ns, end_ns, rate_hz)`` of the force from its first and last message."""
    if first_force is None:
        raise MissingTopicError(f'{src.path}: {topic} has no messages')
    f0 = src.decode(first_force)
    f1 = src.decode(last_force)
    rate = float(f0.sample_rate_hz)
    if not rate > 0:
        raise BagError(f'{src.path}: {topic} sample rate {rate!r} Hz')
    start = int(f0.start_time_ns)
    end = int(f1.start_time_ns + round(len(f1.data) * 1e9 / rate))
    return start, end, rate


def read_small_topics(src: BagSource, cfg: ReportSettings) -> BagContext:
    """Pass 1: the small topics, and the first and last force message.

    Raises
    ------
    BagError
        A topic missing or of the wrong type, no force, a bad sample rate, or
        no crank speed.
    """
    force = cfg.force_topic
    _check_topics(src, force)
    small = _SmallTopics(firing_order(cfg.cylinders))
    first_force = last_force = None
    topics = [
        t
        for t in (CAS_TOPIC, HARMONIC_TOPIC, COMMAND_TOPIC, force, DIAGNOSTICS_TOPIC)
        if t in src.topics
    ]
    for msg in src.messages(topics):
        if msg.topic == force:
            if first_force is None:
                first_force = msg
            last_force = msg
            continue
        small.add(msg.topic, src.decode(msg))
    start, end, rate = _force_extent(src, force, first_force, last_force)
    h = small.harmonic()
    refs = small.references()
    ref = refs.get(small.order)
    if small.cas_t:
        speed_t, speed_rpm = np.array(small.cas_t, np.int64), np.array(small.cas_rpm)
        source = 'engine/cas'
    elif h is not None:
        speed_t, speed_rpm, source = ref[0], h[:, 5], 'acm/harmonic'
    else:
        raise MissingTopicError(
            f'{src.path}: no crank speed in {CAS_TOPIC} or valid {HARMONIC_TOPIC} messages'
        )
    return BagContext(
        speed_t,
        speed_rpm,
        source,
        ref,
        small.t_on_cmd,
        start,
        end,
        rate,
        small.hardware,
        small.controller,
        refs,
    )


# -- the switch-on --------------------------------------------------------------------------
class SwitchOn(NamedTuple):
    """When the ACM came on and how long after it the transient lasts."""

    t_on_ns: int | None  # None: never
    source: str  # 'on-at', 'coil_command' or 'none'
    settle_ns: int

    def state(self, start_ns: int, end_ns: int) -> str:
        """``'off'``, ``'on'`` or ``'transition'`` of a frame ``start_ns .. end_ns``."""
        if self.t_on_ns is None or end_ns <= self.t_on_ns:
            return 'off'
        if start_ns >= self.t_on_ns + self.settle_ns:
            return 'on'
        return 'transition'

    def spans(self, start_ns: int, end_ns: int) -> dict[str, tuple[int, int]]:
        """The off and on parts of the force ``start_ns .. end_ns`` [ns]."""
        t_on = self.t_on_ns
        return {
            'off': (start_ns, t_on if t_on is not None else end_ns),
            'on': (t_on + self.settle_ns if t_on is not None else end_ns, end_ns),
        }


def switch_on(ctx: BagContext, cfg: ReportSettings) -> SwitchOn:
    """``t_on`` from ``--on-at``, else the first enabled coil command, else never.

    Raises
    ------
    BagError
        ``--on-at`` is not inside the recorded force: there would be nothing
        to compare (a typo such as 1000 for 1.0).
    """
    settle_ns = round(cfg.settle_s * 1e9)
    if cfg.on_at_s is not None:
        t_on = ctx.force_start_ns + round(cfg.on_at_s * 1e9)
        if t_on >= ctx.force_end_ns:
            length_s = (ctx.force_end_ns - ctx.force_start_ns) * 1e-9
            raise BagError(
                f'--on-at {cfg.on_at_s:g} s is not inside the force record, which lasts '
                f'{length_s:.3g} s from its first sample'
            )
        return SwitchOn(t_on, 'on-at', settle_ns)
    if ctx.t_on_cmd is not None:
        return SwitchOn(ctx.t_on_cmd, 'coil_command', settle_ns)
    return SwitchOn(None, 'none', settle_ns)


# -- pass 2: the force ---------------------------------------------------------------------
class Envelope:
    """Min and max of the signal per time bucket (the time plot, in bounded memory)."""

    def __init__(self, t0_ns: int, t1_ns: int, points: int) -> None:
        self.t0 = t0_ns
        self.width = max(1, (t1_ns - t0_ns) // points + 1)
        n = points + 1
        self.lo = np.full(n, np.inf)
        self.hi = np.full(n, -np.inf)

    def add(self, t_ns: np.ndarray, x: np.ndarray) -> None:
        idx = np.clip((t_ns - self.t0) // self.width, 0, self.lo.size - 1).astype(np.int64)
        np.minimum.at(self.lo, idx, x)
        np.maximum.at(self.hi, idx, x)

    def curves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ok = np.isfinite(self.lo)
        t = self.t0 + (np.arange(self.lo.size) + 0.5) * self.width
        return t[ok], self.lo[ok], self.hi[ok]


def _spectra(ctx: BagContext, cfg: ReportSettings, span: dict, order: float) -> dict:
    """Off and on accumulators of ``force_spectrum.png``."""
    halves = [(b - a) * 1e-9 / 2 for a, b in span.values() if b > a]
    seg_s = min(cfg.spectrum_segment_s, max([0.25, *halves]))
    fmax = max(250.0, 6 * order * float(np.max(ctx.speed_rpm)) / 60.0)
    return {
        s: SpectrumAccumulator(rate_hz=ctx.rate_hz, segment_s=seg_s, max_frequency_hz=fmax)
        for s in ('off', 'on')
    }


def _band_spectra(ctx: BagContext, cfg: ReportSettings, span: dict) -> dict:
    """Off and on Welch accumulators of the 1/3-octave table.

    One segment length for both states (the same leakage and resolution).
    """
    lengths = [(b - a) * 1e-9 for a, b in span.values() if b > a]
    band_seg_s = min(cfg.third_octave_segment_s, max([0.25, min(lengths, default=0) / 2]))
    band_fmax = third_octave_edges_hz(THIRD_OCTAVE_CENTRES_HZ[-1])[1] * 1.05
    return {
        s: SpectrumAccumulator(
            rate_hz=ctx.rate_hz, segment_s=band_seg_s, max_frequency_hz=band_fmax
        )
        for s in ('off', 'on')
    }


class ForcePass:
    """Pass 2: the force, block by block, into frames, spectra, bands and time curves.

    Parameters
    ----------
    ctx : BagContext
        Pass 1's result.
    cfg : ReportSettings
        Frame lengths, segment lengths, cylinders.
    switch : SwitchOn
        The switch-on; it splits the force into off and on.
    """

    def __init__(self, ctx: BagContext, cfg: ReportSettings, switch: SwitchOn) -> None:
        order = firing_order(cfg.cylinders)

        def speed(t_ns):
            return np.interp(t_ns, ctx.speed_t, ctx.speed_rpm)

        self.rate_hz = ctx.rate_hz
        self.topic = cfg.force_topic
        self.t_on_ns = switch.t_on_ns
        self.tracker = OrderTracker(
            rate_hz=ctx.rate_hz, frame_s=cfg.frame_s, speed=speed, order=order, reference=ctx.ref
        )
        # Every other order the estimator published, tracked the same way.
        self.order_trackers = {order: self.tracker} | {
            k: OrderTracker(
                rate_hz=ctx.rate_hz, frame_s=cfg.frame_s, speed=speed, order=k, reference=ref
            )
            for k, ref in ctx.refs.items()
            if k != order
        }
        # The long-run frames: the same per-frame measurement, a second frame length.
        self.long_tracker = (
            None
            if cfg.long_frame_s == cfg.frame_s
            else OrderTracker(
                rate_hz=ctx.rate_hz, frame_s=cfg.long_frame_s, speed=speed, order=order
            )
        )
        top_hz = _CAMPBELL_ORDERS * float(np.max(ctx.speed_rpm)) / 60.0 + 20.0
        self.campbell = CampbellAccumulator(
            rate_hz=ctx.rate_hz,
            frame_s=_CAMPBELL_FRAME_S,
            speed=speed,
            max_frequency_hz=min(top_hz, 0.5 * ctx.rate_hz),
        )
        self.span = switch.spans(ctx.force_start_ns, ctx.force_end_ns)
        self.spectra = _spectra(ctx, cfg, self.span, order)
        self.bands = _band_spectra(ctx, cfg, self.span)
        self.env = Envelope(ctx.force_start_ns, ctx.force_end_ns, _ENVELOPE_POINTS)
        self.zoom_t: list[np.ndarray] = []
        self.zoom_x: list[np.ndarray] = []
        self.period = 1e9 / ctx.rate_hz  # sample period [ns]
        self.expected: float | None = None  # start of the next block without a gap [ns]
        self.gaps = 0

    def run(self, src: BagSource) -> None:
        """Read every force message of ``src``.

        Raises
        ------
        BagError
            The force changes its sample rate.
        """
        for msg in src.messages([self.topic]):
            m = src.decode(msg)
            x = np.asarray(m.data, dtype=float)
            if not x.size:
                continue
            if abs(float(m.sample_rate_hz) - self.rate_hz) > 1e-6 * self.rate_hz:
                raise BagError(
                    f'{src.path}: {self.topic} changes its sample rate to '
                    f'{m.sample_rate_hz!r} Hz at message {msg.index}'
                )
            self.add(int(m.start_time_ns), x)

    def add(self, start_ns: int, x: np.ndarray) -> None:
        """One block of force samples ``x`` [N], the first at ``start_ns``."""
        if self.expected is not None and abs(start_ns - self.expected) > 0.5 * self.period:
            self.gaps += 1
            for acc in (*self.spectra.values(), *self.bands.values()):
                acc.break_()
        self.expected = start_ns + x.size * self.period
        t = start_ns + np.arange(x.size) * self.period
        for tracker in self.order_trackers.values():
            tracker.add(start_ns, x)
        self.campbell.add(start_ns, x)
        if self.long_tracker is not None:
            self.long_tracker.add(start_ns, x)
        self.env.add(t.astype(np.int64), x)
        self._add_to_states(t, x)
        self._add_zoom(t, x)

    def _add_to_states(self, t: np.ndarray, x: np.ndarray) -> None:
        for s, (a, b) in self.span.items():
            sel = (t >= a) & (t < b)
            if not sel.any():
                continue
            for acc in (self.spectra[s], self.bands[s]):
                if not sel[0]:
                    acc.break_()  # the state begins inside this block
                acc.add(x[sel])
                if not sel[-1]:
                    acc.break_()  # ... or ends inside it

    def _add_zoom(self, t: np.ndarray, x: np.ndarray) -> None:
        if self.t_on_ns is not None:
            near = np.abs(t - self.t_on_ns) <= _ZOOM_S * 1e9
            if np.any(near):
                self.zoom_t.append(t[near])
                self.zoom_x.append(x[near])

    @property
    def frames(self) -> list:
        """The frames of ``frame_s``."""
        return self.tracker.frames

    @property
    def long_frames(self) -> list:
        """The frames of ``long_frame_s`` (those of ``frame_s`` when they are equal)."""
        return self.tracker.frames if self.long_tracker is None else self.long_tracker.frames

    def curves(self, *, has_estimate: bool) -> dict:
        """The curves of the figures: envelope, zoom on the switch-on, off/on spectra."""
        et, elo, ehi = self.env.curves()
        return {
            'envelope': (et, elo, ehi),
            'zoom': (
                np.concatenate(self.zoom_t) if self.zoom_t else np.zeros(0),
                np.concatenate(self.zoom_x) if self.zoom_x else np.zeros(0),
            ),
            'spectrum': {
                s: (a.frequencies_hz, a.amplitude, a.segments) for s, a in self.spectra.items()
            },
            'has_estimate': has_estimate,
            'campbell': (
                self.campbell.frequencies_hz,
                self.campbell.rpm,
                self.campbell.amplitude,
                self.campbell.mid_ns,
            ),
        }
