"""Crank (CAS, 60-2 tooth wheel) and cam (CAM) sensor edges with errors, jitter, timer and faults.

Angle convention (the estimator relies on it)
---------------------------------------------
* The **cycle crank angle** ``theta`` runs in [0, 4 pi) rad over the 720 deg
  four-stroke cycle; ``theta = 0`` is top dead centre of cylinder 1 at the
  start of its power stroke (firing TDC). Firing order 1-3-4-2, one firing
  every 180 deg: cylinder 3 fires at 180 deg, 4 at 360 deg, 2 at 540 deg.
* The **crank revolution angle** is ``theta mod 2 pi``.
* **CAS**: a wheel of ``teeth_per_rev`` (60) pitches of 360/60 = 6 deg with
  ``missing_teeth`` (2) teeth removed, so 58 edges per revolution. The edge of
  tooth ``j`` (``j = 0 .. 57``, ``j = 0`` the first tooth after the gap) is at
  revolution angle ``tooth0_angle_deg + 6 j`` (mod 360) plus that tooth's fixed
  pitch error. With the default ``tooth0_angle_deg = 270`` the gap ends 90 deg
  before cylinder-1 TDC (and before cylinder-4 TDC in the other revolution).
  The pitch before tooth 0 spans the gap: 3 x 6 = 18 deg.
* **CAM**: one edge per 720 deg at cycle angle ``cam_edge_angle_deg``
  (default 630 deg, i.e. 90 deg before cylinder-1 firing TDC). The cam edge
  tells the two revolutions apart.
* The sensors are fixed to the engine block. When the block rolls by ``phi``
  (positive in the crank's sense of rotation) they see ``theta - phi``
  (``EngineSettings.sensor_on_block``; see :mod:`acm_plant_sim.core.engine`).

Edge timing
-----------
Inside each integration step the sensed angle ``psi(t)`` is a cubic Hermite
polynomial through the step's end points (angle and angular speed known at
both ends, :func:`hermite_crossing`); an edge time is the root of
``psi(t) = edge angle``, not the nearest step. The true edge time then gets a
Gaussian timing jitter (``edge_jitter_std_ns``, clipped at
``JITTER_CLIP_SIGMA`` standard deviations) and is quantised to the sensor
timer by flooring to a multiple of ``timer_resolution_ns``
(:class:`EdgeStamper`).

Random streams
--------------
Every random quantity comes from its own stream spawned from the seed
(:func:`random_streams`), so changing one setting's randomness (say the
jitter) leaves the others (the wheel's tooth errors) unchanged. Jitter
deviates are indexed by the edge's sequence number, so a trace does not
depend on how time is cut into blocks.

Faults (``fault_kind``, once, at ``fault_time_s``, on true edge times)
----------------------------------------------------------------------
``missed_tooth``
    The first CAS edge at or after the fault time is not reported.
``extra_edge``
    A spurious CAS edge half a pitch after the first CAS edge at or after
    the fault time (between that tooth and the next one, or inside the gap
    when that tooth is the last before it). It is quantised but not
    jittered.
``dropout``
    No CAS and no CAM edges for ``dropout_duration_s`` from the fault time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_model.errors import ParameterError
from acm_plant_sim.core.kernels import entry, kernel

__all__ = [
    'FAULT_KINDS',
    'ID_SPURIOUS',
    'ID_SUPPRESSED',
    'JITTER_CLIP_SIGMA',
    'STREAMS',
    'CrankWheel',
    'EdgeStamper',
    'hermite_crossing',
    'hermite_value',
    'make_wheel',
    'random_streams',
    'sensor_initial_state',
    'sensor_step',
]

#: Values of ``EngineSettings.fault_kind``; the index is the kernel's fault code.
FAULT_KINDS = ('none', 'missed_tooth', 'extra_edge', 'dropout')
FAULT_NONE, FAULT_MISSED_TOOTH, FAULT_EXTRA_EDGE, FAULT_DROPOUT = range(4)

#: Timing jitter is clipped at this many standard deviations (bounded look-ahead).
JITTER_CLIP_SIGMA = 5.0

#: Names of the independent random streams spawned from the seed, in spawn order.
STREAMS = ('tooth_error', 'cylinder', 'combustion', 'cas_jitter', 'cam_jitter')

#: Tooth index the kernel gives a spurious (``extra_edge``) and a suppressed edge.
ID_SPURIOUS = -1
ID_SUPPRESSED = -2

# Indices of the sensor state kept between steps (float and int parts).
SF_REV_BASE, SF_CAM_NEXT, SF_EXTRA = range(3)
SI_NEXT_TOOTH, SI_FAULT_DONE = range(2)

_TWO_PI = 2.0 * math.pi
_FOUR_PI = 4.0 * math.pi


def random_streams(seed: int) -> dict[str, np.random.Generator]:
    """Independent generators, one per name in :data:`STREAMS`, spawned from ``seed``.

    Parameters
    ----------
    seed : int
        The scenario seed [1], >= 0.
    """
    children = np.random.SeedSequence(int(seed)).spawn(len(STREAMS))
    return {name: np.random.default_rng(ss) for name, ss in zip(STREAMS, children, strict=True)}


@dataclass(frozen=True, eq=False)
class CrankWheel:
    """The crank tooth wheel and the cam edge, with this wheel's fixed tooth errors.

    Attributes
    ----------
    teeth_per_rev : int
        Pitches per revolution including the missing teeth (60) [1].
    missing_teeth : int
        Teeth removed for the reference gap (2) [1].
    tooth0_angle_rad : float
        Nominal revolution angle of tooth 0's edge, the first after the gap [rad].
    tooth_error_rad : ndarray
        Fixed angle error of each tooth's edge, zero mean,
        ``teeth_per_rev - missing_teeth`` values [rad].
    cam_edge_angle_rad : float
        Cycle angle of the cam edge, in [0, 4 pi) [rad].
    """

    teeth_per_rev: int
    missing_teeth: int
    tooth0_angle_rad: float
    tooth_error_rad: np.ndarray
    cam_edge_angle_rad: float

    @property
    def pitch_rad(self) -> float:
        """Angle between neighbouring teeth, 2 pi / teeth_per_rev [rad]."""
        return _TWO_PI / self.teeth_per_rev

    @property
    def edges_per_rev(self) -> int:
        """Edges per revolution, ``teeth_per_rev - missing_teeth`` (58)."""
        return self.teeth_per_rev - self.missing_teeth

    def nominal_edge_angles_rad(self) -> np.ndarray:
        """Revolution angles of the edges without tooth errors, ``tooth0 + j pitch`` [rad].

        Not reduced mod 2 pi: ascending from ``tooth0_angle_rad``.
        """
        return self.tooth0_angle_rad + self.pitch_rad * np.arange(self.edges_per_rev)

    def edge_angles_rad(self) -> np.ndarray:
        """Revolution angles of this wheel's edges, tooth errors included [rad] (ascending)."""
        return self.nominal_edge_angles_rad() + self.tooth_error_rad


def make_wheel(
    *,
    teeth_per_rev: int,
    missing_teeth: int,
    tooth0_angle_deg: float,
    cam_edge_angle_deg: float,
    tooth_error_std_deg: float,
    runout_deg: float = 0.0,
    rng: np.random.Generator,
) -> CrankWheel:
    """A wheel with Gaussian per-tooth angle errors drawn from ``rng``, and a run-out.

    Parameters
    ----------
    teeth_per_rev, missing_teeth : int
        Wheel pitch count and gap size [1].
    tooth0_angle_deg : float
        Revolution angle of the first edge after the gap [deg].
    cam_edge_angle_deg : float
        Cycle angle of the cam edge [deg], 0..720.
    tooth_error_std_deg : float
        Standard deviation of the per-tooth edge angle error [deg]; the drawn
        errors are made zero-mean (a common offset is the wheel's mounting
        angle, i.e. ``tooth0_angle_deg``).
    runout_deg : float, optional
        Amplitude of a once-per-revolution edge angle error ``a sin(psi +
        phi)`` [deg] (a wheel mounted off centre by ``e`` at radius ``R``:
        ``a = e / R``), its phase ``phi`` drawn from ``rng`` after the tooth
        errors (which stay the same); 0: none, nothing drawn.
    rng : numpy.random.Generator
        The wheel's own random stream.
    """
    n = teeth_per_rev - missing_teeth
    if n < 2:
        raise ParameterError(
            f'wheel_missing_teeth = {missing_teeth} leaves fewer than 2 teeth on the wheel'
        )
    err = rng.standard_normal(n) * math.radians(tooth_error_std_deg)
    if runout_deg > 0.0:
        psi = math.radians(tooth0_angle_deg) + np.arange(n) * (_TWO_PI / teeth_per_rev)
        err = err + math.radians(runout_deg) * np.sin(psi + rng.uniform(0.0, _TWO_PI))
    if n > 1:
        err = err - err.mean()
    pitch = 360.0 / teeth_per_rev
    if np.any(np.abs(err) >= math.radians(0.4 * pitch)):
        raise ParameterError(
            f'tooth_pitch_error_std_deg = {tooth_error_std_deg:g} with wheel_runout_deg = '
            f'{runout_deg:g} gives teeth out of order'
        )
    return CrankWheel(
        teeth_per_rev=int(teeth_per_rev),
        missing_teeth=int(missing_teeth),
        tooth0_angle_rad=math.radians(tooth0_angle_deg % 360.0),
        tooth_error_rad=err,
        cam_edge_angle_rad=math.radians(cam_edge_angle_deg % 720.0),
    )


@entry()
def hermite_value(y0: float, v0: float, y1: float, v1: float, h: float, s: float) -> float:
    """Cubic Hermite interpolant at fraction ``s`` of a step.

    Parameters
    ----------
    y0, y1 : float
        Values at the step's start and end [rad].
    v0, v1 : float
        Derivatives at the start and end [rad/s].
    h : float
        Step length [s].
    s : float
        Fraction of the step, 0..1 [1].
    """
    s2 = s * s
    s3 = s2 * s
    return (
        (2.0 * s3 - 3.0 * s2 + 1.0) * y0
        + (s3 - 2.0 * s2 + s) * h * v0
        + (-2.0 * s3 + 3.0 * s2) * y1
        + (s3 - s2) * h * v1
    )


@entry()
def hermite_crossing(y0: float, v0: float, y1: float, v1: float, h: float, target: float) -> float:
    """Fraction ``s`` of a step where the cubic Hermite interpolant reaches ``target``.

    Parameters
    ----------
    y0, y1 : float
        Angle at the step's start and end [rad], ``y0 < target <= y1``.
    v0, v1 : float
        Angular speed at the start and end [rad/s].
    h : float
        Step length [s].
    target : float
        The edge angle [rad].

    Returns
    -------
    float
        ``s`` in [0, 1] [1]; safeguarded Newton iteration, converged to
        about 1e-14 of the step.
    """
    d1 = y1 - y0
    g = target - y0
    a0 = h * v0
    a1 = h * v1
    lo = 0.0
    hi = 1.0
    s = g / d1 if d1 > 0.0 else 0.5
    s = min(max(s, 0.0), 1.0)
    for _ in range(60):
        s2 = s * s
        s3 = s2 * s
        f = (s3 - 2.0 * s2 + s) * a0 + (-2.0 * s3 + 3.0 * s2) * d1 + (s3 - s2) * a1 - g
        if f > 0.0:
            hi = s
        else:
            lo = s
        df = (
            (3.0 * s2 - 4.0 * s + 1.0) * a0
            + (-6.0 * s2 + 6.0 * s) * d1
            + (3.0 * s2 - 2.0 * s) * a1
        )
        s_new = s - f / df if df > 0.0 else 0.5 * (lo + hi)
        if s_new <= lo or s_new >= hi:
            s_new = 0.5 * (lo + hi)
        if abs(s_new - s) < 1e-14:
            return s_new
        s = s_new
    return s


@kernel()
def sensor_step(
    psi0,
    v0,
    psi1,
    v1,
    h_ns,
    step_ns,
    edge_angles,
    pitch,
    sens_f,
    sens_i,
    fault_kind,
    fault_ns,
    fault_end_ns,
    cas_step,
    cas_frac,
    cas_id,
    n_cas,
    cam_step,
    cam_frac,
    cam_ok,
    n_cam,
):
    """Find the CAS and CAM edges the sensed angle crosses in one integration step.

    Parameters
    ----------
    psi0, psi1 : float
        Sensed angle at the step's start and end, in the frame of the
        current cycle (``theta - phi``, not yet wrapped at 4 pi) [rad].
    v0, v1 : float
        Its rate at the start and end [rad/s].
    h_ns : int
        Step length [ns].
    step_ns : int
        Time of the step's start [ns].
    edge_angles : ndarray
        The wheel's edge revolution angles, ascending, tooth errors in [rad].
    pitch : float
        Tooth pitch [rad].
    sens_f, sens_i : ndarray
        Sensor state, updated in place: revolution base angle, next cam edge
        angle, pending extra edge angle (NaN if none); next tooth index,
        fault-done flag.
    fault_kind : int
        Index in :data:`FAULT_KINDS`.
    fault_ns, fault_end_ns : int
        Fault time and end of a dropout [ns].
    cas_step, cas_frac, cas_id : ndarray
        Output: step start [ns], offset within the step [ns] and tooth index
        of each CAS edge found; ``ID_SPURIOUS`` for the spurious edge of an
        ``extra_edge`` fault, ``ID_SUPPRESSED`` for an edge a fault removes
        (kept so that it still draws its jitter deviate: a fault does not
        shift the jitter of the other edges).
    n_cas : int
        CAS edges already in the outputs.
    cam_step, cam_frac, cam_ok : ndarray
        Output for the CAM edges; ``cam_ok`` is 0 for an edge a dropout removes.
    n_cam : int
        CAM edges already in the outputs.

    Returns
    -------
    (int, int)
        Updated ``n_cas`` and ``n_cam`` (-1 if an output array is full).
    """
    h_s = h_ns * 1e-9
    n_teeth = edge_angles.shape[0]
    cap_cas = cas_step.shape[0]
    cap_cam = cam_step.shape[0]
    # -- crank wheel, spurious edge of a fault interleaved by angle --
    while True:
        j = sens_i[SI_NEXT_TOOTH]
        target = sens_f[SF_REV_BASE] + edge_angles[j]
        extra = sens_f[SF_EXTRA]
        use_extra = (not math.isnan(extra)) and extra < target
        if use_extra:
            target = extra
        if target > psi1:
            break
        s = hermite_crossing(psi0, v0, psi1, v1, h_s, target)
        off = s * h_ns
        t_true = step_ns + off
        emit = True
        if use_extra:
            sens_f[SF_EXTRA] = np.nan
            tid = ID_SPURIOUS
        else:
            tid = j
            if (
                fault_kind == FAULT_MISSED_TOOTH
                and sens_i[SI_FAULT_DONE] == 0
                and t_true >= fault_ns
            ):
                emit = False
                sens_i[SI_FAULT_DONE] = 1
            elif (
                fault_kind == FAULT_EXTRA_EDGE
                and sens_i[SI_FAULT_DONE] == 0
                and t_true >= fault_ns
            ):
                sens_f[SF_EXTRA] = target + 0.5 * pitch
                sens_i[SI_FAULT_DONE] = 1
            j += 1
            if j >= n_teeth:
                j = 0
                sens_f[SF_REV_BASE] += _TWO_PI
            sens_i[SI_NEXT_TOOTH] = j
        if fault_kind == FAULT_DROPOUT and fault_ns <= t_true < fault_end_ns:
            emit = False
        if not emit:
            if tid == ID_SPURIOUS:
                continue
            tid = ID_SUPPRESSED
        if n_cas >= cap_cas:
            return -1, n_cam
        cas_step[n_cas] = step_ns
        cas_frac[n_cas] = off
        cas_id[n_cas] = tid
        n_cas += 1
    # -- cam --
    while sens_f[SF_CAM_NEXT] <= psi1:
        target = sens_f[SF_CAM_NEXT]
        s = hermite_crossing(psi0, v0, psi1, v1, h_s, target)
        off = s * h_ns
        t_true = step_ns + off
        sens_f[SF_CAM_NEXT] = target + _FOUR_PI
        if n_cam >= cap_cam:
            return n_cas, -1
        cam_step[n_cam] = step_ns
        cam_frac[n_cam] = off
        cam_ok[n_cam] = (
            0 if fault_kind == FAULT_DROPOUT and fault_ns <= t_true < fault_end_ns else 1
        )
        n_cam += 1
    return n_cas, n_cam


def sensor_initial_state(wheel: CrankWheel, psi0: float) -> tuple[np.ndarray, np.ndarray]:
    """Sensor state whose next edges are the first ones after the sensed angle ``psi0``.

    Parameters
    ----------
    wheel : CrankWheel
        The wheel.
    psi0 : float
        Sensed cycle angle at the start [rad], near 0.

    Returns
    -------
    (ndarray, ndarray)
        ``sens_f`` (float64[3]) and ``sens_i`` (int64[2]) for :func:`sensor_step`.
    """
    angles = wheel.edge_angles_rad()
    rev_base = -2.0 * _TWO_PI
    j = 0
    while rev_base + angles[j] <= psi0:
        j += 1
        if j >= angles.size:
            j = 0
            rev_base += _TWO_PI
    cam = wheel.cam_edge_angle_rad - 2.0 * _FOUR_PI
    while cam <= psi0:
        cam += _FOUR_PI
    sens_f = np.array([rev_base, cam, np.nan])
    sens_i = np.array([j, 0], dtype=np.int64)
    return sens_f, sens_i


class EdgeStamper:
    """Adds timing jitter to true edge times and quantises them to the sensor timer.

    Parameters
    ----------
    jitter_std_ns : float
        Standard deviation of the Gaussian timing jitter [ns] (clipped at
        :data:`JITTER_CLIP_SIGMA` deviations).
    resolution_ns : int
        Sensor timer resolution [ns]; stamps are floored to multiples of it.
    rng : numpy.random.Generator
        This sensor's own jitter stream; deviate ``k`` goes to edge ``k``.
    chunk : int, optional
        Deviates drawn at a time [1] (fixed, so the stream never depends on
        block sizes).
    """

    def __init__(
        self,
        jitter_std_ns: float,
        resolution_ns: int,
        rng: np.random.Generator,
        *,
        chunk: int = 4096,
    ) -> None:
        self._std = float(jitter_std_ns)
        self._res = int(resolution_ns)
        self._rng = rng
        self._chunk = int(chunk)
        self._buf = np.empty(0)
        self._used = 0  # deviates of _buf already given out

    @property
    def lookahead_ns(self) -> int:
        """Largest amount [ns] by which a stamp can precede its true edge time."""
        return math.ceil(JITTER_CLIP_SIGMA * self._std) + self._res + 1

    def stamp(
        self, step_ns: np.ndarray, offset_ns: np.ndarray, *, jittered: np.ndarray | None = None
    ) -> np.ndarray:
        """Stamps of the next edges in sequence.

        Parameters
        ----------
        step_ns : ndarray of int64
            Start of the integration step holding each edge [ns].
        offset_ns : ndarray of float
            True edge time minus ``step_ns`` [ns].
        jittered : ndarray of bool, optional
            Which edges get (and use up) a jitter deviate; all if not given.

        Returns
        -------
        ndarray of int64
            Timer stamps [ns], multiples of the resolution.
        """
        n = len(step_ns)
        if n == 0:
            return np.empty(0, dtype=np.int64)
        off = np.asarray(offset_ns, dtype=np.float64)
        mask = np.ones(n, dtype=bool) if jittered is None else np.asarray(jittered, dtype=bool)
        k = int(np.count_nonzero(mask))
        if self._std > 0.0 and k:
            while self._buf.size - self._used < k:
                new = self._rng.standard_normal(self._chunk)
                self._buf = np.concatenate((self._buf[self._used :], new))
                self._used = 0
            dev = np.zeros(n)
            dev[mask] = self._buf[self._used : self._used + k]
            self._used += k
            clip = JITTER_CLIP_SIGMA
            off = off + self._std * np.clip(dev, -clip, clip)
        t = np.asarray(step_ns, dtype=np.int64) + np.floor(off).astype(np.int64)
        return (t // self._res) * self._res
