"""The exciter rig of the paper's dynamic-stiffness test (Fig. 17) as a program of steps.

A hydraulic exciter moves the engine side of the mount by ``x = X cos(w t)`` at one
frequency after another (a stepped sine), the chassis side sits on a force transducer
(mount_sim's chassis is fixed: ``/lab/transmitted_force`` is that force). Each step starts
at phase 0 and is faded in and out with a raised cosine, so the mount is never stepped.
With ``sweeps: 2`` the program runs twice: the ACM off in the first sweep, on in the
second (the controller enabled at :meth:`ExciterProgram.sweep_s`), so that one recording
gives the passive and the controlled dynamic stiffness at every frequency.

The rig also gives the controller its reference instead of the estimator, as the
paper's rig does (the exciter's own signal): the passive chassis force the displacement
makes on the mount model, ``F = K_yx(j w) X`` (:func:`acm_model.mount.frequency_response`),
on a virtual crank ``theta = w t / 2`` whose order 2 is the excitation
(:func:`virtual_crank`), in the ``HarmonicEstimate`` convention. The mount parameters given
to :meth:`ExciterProgram.reference` are the rig's belief (the datasheet), never the
simulated unit's.

Pure and ROS-free; ``exciter_sim`` (:mod:`acm_plant_sim.exciter_node`) is its node.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acm_model.errors import ParameterError
from acm_model.mount import frequency_response
from acm_model.params import MountParams
from acm_model.settings import setting

__all__ = [
    'CYCLE_RAD',
    'ORDER',
    'ExciterProgram',
    'ExciterSettings',
    'passive_force',
    'virtual_crank',
]

ORDER = 2.0
"""The order of the virtual crank the excitation is (the firing order of an inline 4)."""

CYCLE_RAD = 4.0 * math.pi
"""One cycle of the virtual crank (720 deg) [rad]."""


def virtual_crank(freq_hz: float, t_ns: int) -> tuple[float, float]:
    """Crank angle in its 720 deg cycle [rad] and speed [rad/s] whose order 2 is ``freq_hz``
    at ``t_ns`` after the excitation's phase 0."""
    speed = 2.0 * math.pi * freq_hz / ORDER
    return math.fmod(speed * t_ns * 1e-9, CYCLE_RAD), speed


def passive_force(mount: MountParams, freq_hz: float, amplitude_m: float) -> complex:
    """``K_yx(j w) X``: the passive chassis-force phasor of ``X cos(w t)`` [N]."""
    return complex(frequency_response(mount, freq_hz).kyx[0]) * amplitude_m


@dataclass(frozen=True)
class ExciterSettings:
    """The stepped sine of the exciter rig."""

    frequencies_hz: tuple = setting(
        (20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0),
        unit='Hz',
        description='frequencies of the stepped sine, in the order run (each 1 .. 1000)',
    )
    amplitude_m: float = setting(
        1.0e-4,
        unit='m',
        low=0.0,
        low_exclusive=True,
        high=2.0e-3,
        description='engine-side displacement amplitude X (the paper: 0.1 mm)',
    )
    dwell_s: float = setting(
        1.5,
        unit='s',
        low=0.2,
        high=600.0,
        description='time at each frequency, its fades included',
    )
    fade_s: float = setting(
        0.2,
        unit='s',
        low=0.0,
        high=10.0,
        description='raised-cosine fade in and out at each step (less than half dwell_s)',
    )
    sweeps: int = setting(
        2,
        unit='1',
        low=1,
        high=2,
        description='1: the frequencies once; 2: twice, the ACM off in the first sweep and on '
        'in the second (enable the controller at the sweep length)',
    )

    def validate(self) -> None:
        f = self.frequencies_hz
        if not f:
            raise ParameterError('frequencies_hz: at least one frequency')
        for v in f:
            if isinstance(v, bool) or not isinstance(v, int | float) or not 1.0 <= v <= 1000.0:
                raise ParameterError(f'frequencies_hz: {v!r} is not a frequency of 1 .. 1000 Hz')
        if not 2.0 * self.fade_s < self.dwell_s:
            raise ParameterError(
                f'fade_s = {self.fade_s:g} s must be less than half of dwell_s = '
                f'{self.dwell_s:g} s'
            )


class ExciterProgram:
    """The stepped sine in time: displacement samples and the rig's reference.

    >>> p = ExciterProgram(ExciterSettings(frequencies_hz=(20.0, 50.0), dwell_s=1.0))
    >>> p.sweep_s, p.length_s
    (2.0, 4.0)
    >>> p.step_at(2.5)
    (1, 20.0, 0.5)
    """

    def __init__(self, settings: ExciterSettings) -> None:
        settings.validate()
        self.settings = settings
        self._freqs = np.asarray(settings.frequencies_hz, float)
        self._kyx: dict[float, complex] = {}
        self._steps = settings.sweeps * len(self._freqs)

    @property
    def sweep_s(self) -> float:
        """Length of one sweep [s]: where the second (ACM on) begins."""
        return len(self._freqs) * self.settings.dwell_s

    @property
    def length_s(self) -> float:
        """Length of the whole program [s]."""
        return self.settings.sweeps * self.sweep_s

    def step_at(self, t_s: float) -> tuple[int, float, float]:
        """(sweep, frequency [Hz], time into its step [s]) at ``t_s``; past the end, the
        last step's end."""
        dwell = self.settings.dwell_s
        k = min(max(int(t_s // dwell), 0), self.settings.sweeps * len(self._freqs) - 1)
        return k // len(self._freqs), float(self._freqs[k % len(self._freqs)]), t_s - k * dwell

    def envelope(self, tau_s: np.ndarray | float) -> np.ndarray:
        """The step's fade at ``tau_s`` into it [1]: raised cosine in and out."""
        tau = np.asarray(tau_s, float)
        s = self.settings
        env = np.where((tau >= 0.0) & (tau < s.dwell_s), 1.0, 0.0)
        if s.fade_s > 0.0:
            rise = np.clip(tau / s.fade_s, 0.0, 1.0)
            fall = np.clip((s.dwell_s - tau) / s.fade_s, 0.0, 1.0)
            env = env * (0.5 - 0.5 * np.cos(np.pi * np.minimum(rise, fall)))
        return env

    def displacement(self, t_s: np.ndarray) -> np.ndarray:
        """``X env cos(w tau)`` at the times ``t_s`` [s] of the program [m]; 0 after it."""
        t = np.asarray(t_s, float)
        dwell = self.settings.dwell_s
        n = self.settings.sweeps * len(self._freqs)
        k = np.floor(t / dwell).astype(np.int64)
        inside = (k >= 0) & (k < n)
        kk = np.clip(k, 0, n - 1)
        f = self._freqs[kk % len(self._freqs)]
        tau = t - kk * dwell
        x = self.settings.amplitude_m * self.envelope(tau) * np.cos(2.0 * np.pi * f * tau)
        return np.where(inside, x, 0.0)

    def reference(self, mount: MountParams, t_ns: int) -> tuple[float, float, float, float, float]:
        """The rig's reference at ``t_ns``: (crank angle [rad], speed [rad/s], frequency
        [Hz], amplitude [N], phase [rad]) of the passive force on ``mount`` (the belief)."""
        _, f, tau_s = self.step_at(t_ns * 1e-9)
        dwell_ns = round(self.settings.dwell_s * 1e9)
        tau_ns = int(t_ns) - min(int(t_ns) // dwell_ns, self._steps - 1) * dwell_ns
        if f not in self._kyx:
            self._kyx[f] = passive_force(mount, f, self.settings.amplitude_m)
        inside = 0 <= t_ns < self._steps * dwell_ns
        force = self._kyx[f] * float(self.envelope(tau_s)) if inside else 0j
        theta, speed = virtual_crank(f, tau_ns)
        return theta, speed, f, abs(force), math.atan2(force.imag, force.real)
