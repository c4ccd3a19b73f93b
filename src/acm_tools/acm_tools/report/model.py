"""What ``acm-report`` is configured by and what it finds: settings, results, constants.

The topics it reads, the files it may write, the 1/3-octave centres and the
band goal; :class:`ReportSettings` (the command's options) and
:class:`BagReport` (the numbers of ``report.json`` and the curves of the
figures).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from acm_bag.errors import BagError

__all__ = [
    'BAND_FLOOR_N',
    'BAND_RISE_LIMIT_DB',
    'CAS_TOPIC',
    'COMMAND_TOPIC',
    'FORCE_TOPIC',
    'HARMONIC_TOPIC',
    'LEVEL_FLOOR_N',
    'OUTPUT_FILES',
    'THIRD_OCTAVE_CENTRES_HZ',
    'BagReport',
    'ReportSettings',
]

FORCE_TOPIC = '/lab/transmitted_force'
CAS_TOPIC = '/engine/cas'
HARMONIC_TOPIC = '/acm/harmonic'
COMMAND_TOPIC = '/acm/coil_command'
DIAGNOSTICS_TOPIC = '/diagnostics'

#: Every file the report may write (a re-run removes those it no longer makes).
OUTPUT_FILES = (
    'force_time.png',
    'force_spectrum.png',
    'campbell.png',
    'frf.png',
    'frf.csv',
    'order_vs_rpm.png',
    'harmonic_estimate.png',
    'third_octave.png',
    'frames.csv',
    'report.json',
    'summary.md',
)

#: IEC 61260-1 base-10 nominal 1/3-octave centre frequencies of the table [Hz].
THIRD_OCTAVE_CENTRES_HZ = (
    5.0,
    6.3,
    8.0,
    10.0,
    12.5,
    16.0,
    20.0,
    25.0,
    31.5,
    40.0,
    50.0,
    63.0,
    80.0,
    100.0,
    125.0,
    160.0,
    200.0,
    250.0,
    315.0,
    400.0,
    500.0,
    630.0,
    800.0,
    1000.0,
    1250.0,
    1600.0,
    2000.0,
)
#: Bands whose ACM-on level exceeds this count for the band goal [N RMS].
BAND_FLOOR_N = 0.03
#: The band goal: no counted band raised by more than this [dB].
BAND_RISE_LIMIT_DB = 1.0
#: Band levels below this count as this (finite dB) [N RMS].
LEVEL_FLOOR_N = 1e-9


@dataclass(frozen=True)
class ReportSettings:
    """How the bag is analysed.

    Attributes
    ----------
    on_at_s : float or None
        ACM on, seconds after the first force sample [s]; None: from the first
        enabled ``/acm/coil_command``.
    settle_s : float
        Left out after ``t_on`` [s].
    frame_s : float
        Analysis frame of the off/on levels and ``frames.csv`` [s].
    long_frame_s : float
        Frame of the long-run median and worst reduction [s].
    cylinders : int
        Inline four-stroke: firing order ``z / 2`` [1].
    spectrum_segment_s : float
        Longest segment of ``force_spectrum.png`` (resolution 0.5 Hz) [s].
    third_octave_segment_s : float
        Longest Welch segment of the 1/3-octave table (resolution 0.25 Hz) [s].
    namespace : str
        ``''``, or the namespace of the ACM to report on in a bag of several (``/front``).
    force_topic : str
        The chassis force the report is about (``acm_msgs/SampledSignal`` [N]), under
        ``namespace``; default :data:`FORCE_TOPIC`, the mount's load cell.
    """

    on_at_s: float | None = None
    settle_s: float = 0.5
    frame_s: float = 0.5
    cylinders: int = 4
    spectrum_segment_s: float = 2.0
    long_frame_s: float = 1.0
    third_octave_segment_s: float = 4.0
    namespace: str = ''
    force_topic: str = FORCE_TOPIC

    def validate(self) -> None:
        """Raise :class:`BagError` (one line, the option named) for a bad setting."""
        if not 0.05 <= self.frame_s <= 10.0:
            raise BagError(f'--frame-s {self.frame_s!r} must be within 0.05 .. 10 s')
        if not 0.05 <= self.long_frame_s <= 60.0:
            raise BagError(f'--long-frame-s {self.long_frame_s!r} must be within 0.05 .. 60 s')
        if not 0.25 <= self.third_octave_segment_s <= 60.0:
            raise BagError(
                f'third_octave_segment_s {self.third_octave_segment_s!r} must be '
                f'within 0.25 .. 60 s'
            )
        if self.namespace and not (
            self.namespace.startswith('/') and len(self.namespace.strip('/')) > 0
        ):
            raise BagError(f'--namespace {self.namespace!r}: expected /NAME (e.g. /front)')
        t = self.force_topic
        if not (t.startswith('/') and t.strip('/') and '//' not in t and ' ' not in t):
            raise BagError(f'--topic {t!r}: expected an absolute topic name (e.g. {FORCE_TOPIC})')
        if not self.settle_s >= 0:
            raise BagError(f'--settle {self.settle_s!r} must not be negative')
        if self.on_at_s is not None and not self.on_at_s >= 0:
            raise BagError(f'--on-at {self.on_at_s!r} must not be negative')
        if not (
            isinstance(self.cylinders, int)
            and 2 <= self.cylinders <= 16
            and self.cylinders % 2 == 0
        ):
            raise BagError(f'--cylinders {self.cylinders!r}: an even number 2 .. 16')


@dataclass
class BagReport:
    """The numbers of a report (``report.json``) and the curves for its figures."""

    bag: str
    force_start_ns: int
    force_end_ns: int
    rate_hz: float
    t_on_ns: int | None
    t_on_source: str  # 'on-at', 'coil_command' or 'none'
    speed_source: str  # 'engine/cas' or 'acm/harmonic'
    order: float
    rpm_min: float
    rpm_max: float
    run_up: bool
    #: The chassis-force topic the report read (``--topic``).
    force_topic: str = FORCE_TOPIC
    #: The simulated hardware mount_sim ran (its /diagnostics), None if the bag does not say.
    hardware: str | None = None
    #: The controller's configuration (its /diagnostics), None if the bag does not say.
    controller: str | None = None
    firing_hz_off: float | None = None
    firing_hz_on: float | None = None
    order_off_n: float | None = None
    order_on_n: float | None = None
    order_reduction_db: float | None = None
    rms_off_n: float | None = None
    rms_on_n: float | None = None
    rms_reduction_db: float | None = None
    frames_off: int = 0
    frames_on: int = 0
    estimate_frames: int = 0
    estimate_amplitude_error_db: float | None = None  # mean 20 log10(est / measured), ACM off
    estimate_phase_error_deg: float | None = None  # mean wrap(est - measured), ACM off
    estimate_phase_rms_deg: float | None = None
    # Per order /acm/harmonic estimates (the firing order among them), dicts: order,
    # frames_off, frames_on, off_n, on_n, reduction_db (ACM off against on, as the firing
    # order's above), estimate_frames, estimate_amplitude_error_db, estimate_phase_error_deg
    # (ACM off; None where a part is missing).
    estimated_orders: list = field(default_factory=list)
    # The measured frequency response /lab/engine_displacement -> force (frf.csv, frf.png):
    # Welch segments per state (0: none), their length [s]; None without the displacement.
    frf_segment_s: float | None = None
    frf_segments_off: int = 0
    frf_segments_on: int = 0
    # Where the displacement has its peaks in both states (an exciter's steps, an engine's
    # orders): dicts frequency_hz, off_n_per_m, on_n_per_m, ratio (on / off), coherence_off,
    # coherence_on (acm_tools.report.frf.stiffness_at_peaks).
    stiffness_at_peaks: list = field(default_factory=list)
    late_or_gaps: int = 0
    # Windows of the figures above: [start, end] of their frames, s after the first force sample.
    off_window_s: list | None = None
    on_window_s: list | None = None
    frame_s: float = 0.5  # frame of the figures above [s]
    # Long run: one reduction per long frame wholly in "on", against order_off_n / rms_off_n.
    long_frame_s: float = 1.0
    long_frames_on: int = 0
    long_on_window_s: list | None = None
    order_reduction_median_db: float | None = None
    order_reduction_worst_db: float | None = None  # the smallest frame reduction
    order_reduction_worst_t_s: float | None = None  # mid of that frame [s after first sample]
    rms_reduction_median_db: float | None = None
    rms_reduction_worst_db: float | None = None
    rms_reduction_worst_t_s: float | None = None
    # 1/3-octave bands of the chassis force: dicts centre_hz, lower_hz, upper_hz,
    # off_n_rms, on_n_rms, change_db (20 log10(on / off), positive: raised), spread_db
    # (the change the two windows alone can show for noise-like content, 90 %).
    third_octave: list = field(default_factory=list)
    third_octave_segment_s: float | None = None
    third_octave_resolution_hz: float | None = None
    third_octave_segments_off: int = 0
    third_octave_segments_on: int = 0
    third_octave_off_window_s: list | None = None
    third_octave_on_window_s: list | None = None
    band_floor_n: float = BAND_FLOOR_N
    band_rise_limit_db: float = BAND_RISE_LIMIT_DB
    worst_band_rise_db: float | None = None  # largest change_db, bands on > floor
    worst_band_centre_hz: float | None = None
    band_goal_met: bool | None = None  # worst_band_rise_db <= the limit
    # centres [Hz] of the bands above the floor raised beyond the limit and beyond spread_db
    bands_raised_beyond_spread_hz: list = field(default_factory=list)
    curves: dict = field(default_factory=dict, repr=False)
    frames: list = field(default_factory=list, repr=False)
    long_frames: list = field(default_factory=list, repr=False)

    def numbers(self) -> dict:
        """The ``report.json`` content: every field but the curves and the frame lists."""
        d = asdict(self)
        d.pop('curves')
        d.pop('frames')
        d.pop('long_frames')
        return d
