"""Linear model of the active hydraulic engine mount with base motion (paper Section 3.2).

The model is assembled from the physical equations (1)-(6) of the paper, not
from its printed closed forms (11). One set of equations gives both the
frequency response and the time-domain state-space form, so the simulator and
every transfer function the controller or estimator uses are the same model.

Coordinates and signs (paper Fig. 5)
------------------------------------
``x``   engine-side displacement of the mount top [m]
``y``   chassis-side (base) displacement [m]
``x_c`` absolute displacement of the actuator runner [m]; ``x_r = x_c - y``
        is the runner displacement relative to the base, the one the coils see
``x_t`` displacement of the fluid column in the inertia track [m]
``P``   upper-chamber pressure variable of Eqs. 1-7 [Pa]. With the continuity
        equation written as in Eq. 6, ``P`` is *negative* when the rubber is
        compressed (``x - y > 0``): it is minus the gauge pressure.
``F_x`` force the mount exerts on the engine [N]
``F_y`` force the mount transmits to the chassis [N]
``f_c`` actuator force on the runner [N] (reaction ``-f_c`` on the base)

Equations (with Z_c = m_c s^2 + R_c s + K_c, Z_t = m_t s^2 + R_t s + K_t)::

    F_x = -K_r (x - y) + A_e P                                          (1)
    F_y =  K_r (x - y) - (A_e - A_c) P + R_c (x_c' - y') + K_c (x_c - y) - f_c   (2)
    C_b P = A_t x_t + A_c (x_c - y) - A_e (x - y)                       (3, 6)
    m_t x_t'' + R_t x_t' + K_t x_t = -A_t P                             (4)
    m_c x_c'' + R_c (x_c' - y') + K_c (x_c - y) = -A_c P + f_c          (5)

Eliminating the internal coordinates (with D = A_c^2 Z_t + A_t^2 Z_c + C_b Z_t Z_c)::

    K_xx = F_x/X = -K_r - A_e^2 Z_c Z_t / D
    K_xy = F_x/Y =  K_r + A_e (A_e Z_c - A_c m_c s^2) Z_t / D  = K_yx
    K_yy = F_y/Y = -K_r - m_c s^2 (R_c s + K_c) / Z_c - (A_e Z_c - A_c m_c s^2)^2 Z_t / (Z_c D)
    T_xc = F_x/f_c =  A_e A_c Z_t / D
    T_yc = F_y/f_c = -m_c s^2 / Z_c - A_c (A_e Z_c - A_c m_c s^2) Z_t / (Z_c D)

Findings on the printed closed forms (Eq. 11)
---------------------------------------------
Derived again from Eqs. 1-6 and checked numerically against the state-space
form (tests in ``test/unit/test_mount_model.py``):

* Eq. 7 (pressure), K_xx, K_xy, K_yx and T_xc are printed correctly.
* **K_yy is misprinted.** Its second term prints
  ``(A_e Z_c - A_e m_c s^2)(A_e m_c s^2 - A_e Z_c)``; the runner-inertia terms
  carry ``A_c``, not ``A_e``: ``-(A_e Z_c - A_c m_c s^2)^2``. The printed form
  agrees at s = 0 (so a static test cannot see it) but violates passivity:
  the imaginary part of the chassis-side dynamic stiffness changes sign, i.e.
  the printed mount would generate energy.
* **T_yc is misprinted.** Its numerator prints ``A_e A_c Z_c - A_e^2 m_c s^2``;
  it must be ``A_e A_c Z_c - A_c^2 m_c s^2``. Reciprocity (Maxwell-Betti)
  catches it: T_yc must equal the relative runner displacement per unit base
  displacement, (X_c - Y)/Y with x = f_c = 0, and likewise T_xc = X_c/X, which
  is the paper's own Eq. 27.
* Eq. 10 writes ``-K_xx`` and ``-K_yy`` in the matrix while Eqs. 8-9 define
  ``F_x = K_xx X + ...``; this module follows Eqs. 8-9. The physical
  driving-point dynamic stiffness at the engine side is ``-K_xx`` (force the
  engine must apply per unit displacement), see :func:`driving_point_stiffness`.
* Table 2's unit of C_b (m^3/N) must be m^5/N: C_b = dV_b / P.

State-space form
----------------
States ``z = [x_c, x_t, v_c, v_t]``; inputs ``u = [x, y, v_y, f_c]`` where
``v_y = dy/dt``. The base velocity is an input of its own because the runner
damper R_c is tied to the base: F_y responds to the base velocity directly
(K_yy grows like R_c s), which no proper transfer function of y alone can
represent. Outputs ``[F_x, F_y, x_c, x_r, x_t, P]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acm_model.errors import ParameterError
from acm_model.params import MountParams

__all__ = [
    'INPUTS',
    'OUTPUTS',
    'STATES',
    'DiscreteMount',
    'MountResponse',
    'StateSpace',
    'driving_point_stiffness',
    'frequency_response',
    'frequency_response_state_space',
    'loss_angle_deg',
    'printed_closed_forms',
    'runner_compliance',
    'state_space',
    'static_stiffness',
]

STATES = ('x_c', 'x_t', 'v_c', 'v_t')
INPUTS = ('x', 'y', 'v_y', 'f_c')
OUTPUTS = ('F_x', 'F_y', 'x_c', 'x_r', 'x_t', 'P')


@dataclass(frozen=True)
class MountResponse:
    """The six transfer functions of Eqs. 8-9 at given frequencies.

    Attributes
    ----------
    freq_hz : numpy.ndarray
        Frequencies [Hz].
    kxx, kxy, kyx, kyy : numpy.ndarray of complex
        F_x/X, F_x/Y, F_y/X, F_y/Y [N/m] (Eqs. 8-9 sign convention).
    txc, tyc : numpy.ndarray of complex
        F_x/f_c and F_y/f_c [1].
    """

    freq_hz: np.ndarray
    kxx: np.ndarray
    kxy: np.ndarray
    kyx: np.ndarray
    kyy: np.ndarray
    txc: np.ndarray
    tyc: np.ndarray


@dataclass(frozen=True)
class StateSpace:
    """Continuous state-space model ``z' = A z + B u``, ``w = C z + D u``.

    Names of states, inputs and outputs are :data:`STATES`, :data:`INPUTS`
    and :data:`OUTPUTS`; SI units throughout.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray


def _impedances(p: MountParams, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    zc = p.runner_mass_kg * s**2 + p.actuator_damping_n_s_per_m * s + p.actuator_stiffness_n_per_m
    zt = p.track_fluid_mass_kg * s**2 + p.track_damping_n_s_per_m * s + p.bulge_stiffness_n_per_m
    ac, at, cb = p.decoupler_area_m2, p.track_area_m2, p.volumetric_compliance_m5_per_n
    den = ac**2 * zt + at**2 * zc + cb * zt * zc
    return zc, zt, den


def _s_of(freq_hz: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    if not np.all(np.isfinite(f)) or np.any(f < 0.0):
        raise ParameterError('frequencies must be finite and >= 0 Hz')
    return f, 2j * np.pi * f


def frequency_response(params: MountParams, freq_hz: np.ndarray | float) -> MountResponse:
    """Transfer functions of Eqs. 8-9 from the corrected closed forms.

    Parameters
    ----------
    params : MountParams
        Mount parameters (Table 2).
    freq_hz : array_like
        Frequencies [Hz], >= 0.

    Returns
    -------
    MountResponse
        K_xx, K_xy, K_yx, K_yy [N/m] and T_xc, T_yc [1].

    Notes
    -----
    See the module docstring for the derivation from Eqs. 1-6 and for which
    printed forms of Eq. 11 are misprinted.
    """
    f, s = _s_of(freq_hz)
    p = params
    zc, zt, den = _impedances(p, s)
    kr, ae, ac = p.main_stiffness_n_per_m, p.piston_area_m2, p.decoupler_area_m2
    mcs2 = p.runner_mass_kg * s**2
    rk = p.actuator_damping_n_s_per_m * s + p.actuator_stiffness_n_per_m
    q = ae * zc - ac * mcs2
    kxx = -kr - ae**2 * zc * zt / den
    kxy = kr + ae * q * zt / den
    kyx = kxy.copy()
    kyy = -kr - mcs2 * rk / zc - q**2 * zt / (zc * den)
    txc = ae * ac * zt / den
    tyc = -mcs2 / zc - ac * q * zt / (zc * den)
    return MountResponse(f, kxx, kxy, kyx, kyy, txc, tyc)


def printed_closed_forms(params: MountParams, freq_hz: np.ndarray | float) -> MountResponse:
    """The closed forms exactly as printed in the paper's Eq. 11, misprints included.

    Kept only to document and test the misprints (see the module docstring);
    use :func:`frequency_response` for anything else.
    """
    f, s = _s_of(freq_hz)
    p = params
    zc, zt, den = _impedances(p, s)
    kr, ae, ac = p.main_stiffness_n_per_m, p.piston_area_m2, p.decoupler_area_m2
    mcs2 = p.runner_mass_kg * s**2
    rk = p.actuator_damping_n_s_per_m * s + p.actuator_stiffness_n_per_m
    kxx = -kr - ae**2 * zc * zt / den
    kxy = kr - (ae * ac * mcs2 - ae**2 * zc) * zt / den
    kyx = kxy.copy()
    kyy = -(kr + mcs2 * rk / zc) + (ae * zc - ae * mcs2) * (ae * mcs2 - ae * zc) * zt / (zc * den)
    txc = ae * ac * zt / den
    tyc = -mcs2 / zc - zt * (ae * ac * zc - ae**2 * mcs2) / (zc * den)
    return MountResponse(f, kxx, kxy, kyx, kyy, txc, tyc)


def state_space(params: MountParams) -> StateSpace:
    """Continuous state-space form of Eqs. 1-6.

    Returns
    -------
    StateSpace
        States :data:`STATES`, inputs :data:`INPUTS`, outputs :data:`OUTPUTS`.
    """
    p = params
    kr, cb = p.main_stiffness_n_per_m, p.volumetric_compliance_m5_per_n
    ae, ac, at = p.piston_area_m2, p.decoupler_area_m2, p.track_area_m2
    mc, mt = p.runner_mass_kg, p.track_fluid_mass_kg
    rc, rt = p.actuator_damping_n_s_per_m, p.track_damping_n_s_per_m
    kc, kt = p.actuator_stiffness_n_per_m, p.bulge_stiffness_n_per_m

    # P = pz @ z + pu @ u  (Eqs. 3 and 6)
    pz = np.array([ac / cb, at / cb, 0.0, 0.0])
    pu = np.array([-ae / cb, (ae - ac) / cb, 0.0, 0.0])

    a = np.zeros((4, 4))
    b = np.zeros((4, 4))
    a[0, 2] = 1.0
    a[1, 3] = 1.0
    # Eq. 5: m_c v_c' = -A_c P + f_c - R_c (v_c - v_y) - K_c (x_c - y)
    a[2] = -ac * pz / mc
    a[2, 0] -= kc / mc
    a[2, 2] -= rc / mc
    b[2] = -ac * pu / mc
    b[2, 1] += kc / mc
    b[2, 2] += rc / mc
    b[2, 3] += 1.0 / mc
    # Eq. 4: m_t v_t' = -A_t P - R_t v_t - K_t x_t
    a[3] = -at * pz / mt
    a[3, 1] -= kt / mt
    a[3, 3] -= rt / mt
    b[3] = -at * pu / mt

    c = np.zeros((6, 4))
    d = np.zeros((6, 4))
    # Eq. 1: F_x = -K_r (x - y) + A_e P
    c[0] = ae * pz
    d[0] = ae * pu
    d[0, 0] -= kr
    d[0, 1] += kr
    # Eq. 2: F_y = K_r (x - y) - (A_e - A_c) P + R_c (v_c - v_y) + K_c (x_c - y) - f_c
    c[1] = -(ae - ac) * pz
    c[1, 0] += kc
    c[1, 2] += rc
    d[1] = -(ae - ac) * pu
    d[1, 0] += kr
    d[1, 1] += -kr - kc
    d[1, 2] -= rc
    d[1, 3] -= 1.0
    c[2, 0] = 1.0  # x_c
    c[3, 0] = 1.0  # x_r = x_c - y
    d[3, 1] = -1.0
    c[4, 1] = 1.0  # x_t
    c[5] = pz  # P
    d[5] = pu
    return StateSpace(a, b, c, d)


def frequency_response_state_space(
    params: MountParams, freq_hz: np.ndarray | float
) -> MountResponse:
    """Transfer functions of Eqs. 8-9 evaluated from :func:`state_space`.

    The base input enters as both ``y`` and ``v_y = s y``. This is the
    independent check of :func:`frequency_response`.
    """
    f, s = _s_of(freq_hz)
    ss = state_space(params)
    n = ss.a.shape[0]
    g = np.empty((len(f), ss.c.shape[0], ss.b.shape[1]), dtype=complex)
    for k, sk in enumerate(s):
        g[k] = ss.c @ np.linalg.solve(sk * np.eye(n) - ss.a, ss.b) + ss.d
    ix, iy, ivy, ifc = (INPUTS.index(n_) for n_ in ('x', 'y', 'v_y', 'f_c'))
    ofx, ofy = OUTPUTS.index('F_x'), OUTPUTS.index('F_y')
    base = g[:, :, iy] + s[:, None] * g[:, :, ivy]
    return MountResponse(
        f,
        kxx=g[:, ofx, ix],
        kxy=base[:, ofx],
        kyx=g[:, ofy, ix],
        kyy=base[:, ofy],
        txc=g[:, ofx, ifc],
        tyc=g[:, ofy, ifc],
    )


def driving_point_stiffness(params: MountParams, freq_hz: np.ndarray | float) -> np.ndarray:
    """Engine-side driving-point dynamic stiffness ``-F_x/X`` (base fixed) [N/m].

    This is the stiffness a test machine measures when it moves the mount top
    and reads the force it must apply (paper Fig. 8a). Equals ``-K_xx``.
    """
    return -frequency_response(params, freq_hz).kxx


def loss_angle_deg(stiffness: np.ndarray) -> np.ndarray:
    """Loss angle of a complex dynamic stiffness [deg]: ``atan2(Im K, Re K)``."""
    return np.degrees(np.angle(np.asarray(stiffness)))


def static_stiffness(params: MountParams) -> float:
    """Static (0 Hz) stiffness of the mount [N/m].

    Notes
    -----
    At s = 0 the fluid acts as a spring of ``A_e^2 / C_total`` in parallel
    with K_r, with the volumetric compliances in parallel:
    ``C_total = C_b + A_c^2 / K_c + A_t^2 / K_t``.
    """
    p = params
    c_total = (
        p.volumetric_compliance_m5_per_n
        + p.decoupler_area_m2**2 / p.actuator_stiffness_n_per_m
        + p.track_area_m2**2 / p.bulge_stiffness_n_per_m
    )
    return p.main_stiffness_n_per_m + p.piston_area_m2**2 / c_total


def runner_compliance(params: MountParams, freq_hz: np.ndarray | float) -> np.ndarray:
    """Runner displacement relative to the base per unit actuator force, x and y fixed [m/N].

    Notes
    -----
    ``X_c / f_c = (A_t^2 + C_b Z_t) / D``. Where the inertia track is blocked
    (well above its resonance) this tends to
    ``1 / (m_c s^2 + R_c s + K_c + A_c^2 / C_b)``, the runner equation Eq. 14
    with its damping R_c, which Eq. 15 leaves out. With engine motion the
    runner moves by ``T_xc X`` in addition (Eq. 27 is T_xc, by reciprocity).
    """
    _, s = _s_of(freq_hz)
    _, zt, den = _impedances(params, s)
    return (params.track_area_m2**2 + params.volumetric_compliance_m5_per_n * zt) / den


class DiscreteMount:
    """Exact discretisation of :func:`state_space` for a fixed step.

    Each input is either held constant over a step (zero-order hold) or
    interpolated linearly between step boundaries (first-order hold, the
    exact solution for piecewise-linear inputs). The simulator drives the
    displacements ``x``, ``y``, ``v_y`` with first-order hold (they are
    sampled signals) and the actuator force ``f_c``, which it updates once per
    step from the runner position, with zero-order hold.

    Parameters
    ----------
    params : MountParams
        Mount parameters.
    dt_s : float
        Integration step [s], > 0.
    foh_inputs : tuple of str
        Names of the inputs (of :data:`INPUTS`) that use first-order hold;
        the others use zero-order hold. Default: none (all ZOH).

    Notes
    -----
    ``expm([[A, B, 0], [0, 0, I], [0, 0, 0]] dt)`` gives ``Phi``, ``Gamma_1``
    and ``Gamma_2`` with ``z_{k+1} = Phi z_k + Gamma_1 u_k + Gamma_2 (u_{k+1} -
    u_k)`` (Franklin, Powell & Workman, Digital Control, Section 6.3).

    Examples
    --------
    >>> from acm_model.params import load_mount_params
    >>> m = DiscreteMount(load_mount_params(), dt_s=5e-5)
    >>> out = m.step([1e-4, 0.0, 0.0, 0.0])   # one step of x = 0.1 mm
    >>> out.shape
    (6,)
    """

    def __init__(
        self, params: MountParams, *, dt_s: float, foh_inputs: tuple[str, ...] = ()
    ) -> None:
        if not np.isfinite(dt_s) or dt_s <= 0.0:
            raise ParameterError(f'integration step must be > 0 s, got {dt_s!r}')
        unknown = [n for n in foh_inputs if n not in INPUTS]
        if unknown:
            raise ParameterError(f'unknown input {unknown[0]!r}: inputs are {INPUTS}')
        self.params = params
        self.dt_s = float(dt_s)
        ss = state_space(params)
        n, m = ss.b.shape
        aug = np.zeros((n + 2 * m, n + 2 * m))
        aug[:n, :n] = ss.a * dt_s
        aug[:n, n : n + m] = ss.b * dt_s
        aug[n : n + m, n + m :] = np.eye(m)
        import scipy.linalg  # only here: ~20 MB of RSS that the controller node does not need

        e = scipy.linalg.expm(aug)
        self.ad = e[:n, :n]
        self.bd = e[:n, n : n + m]
        self.bd1 = e[:n, n + m :].copy()
        foh = np.array([name in foh_inputs for name in INPUTS])
        self.bd1[:, ~foh] = 0.0
        self.c = ss.c
        self.d = ss.d
        self.state = np.zeros(n)
        self._u_prev: np.ndarray | None = None

    def reset(self, state: np.ndarray | None = None) -> None:
        """Set the state [x_c, x_t, v_c, v_t] (SI), zero by default."""
        self.state = np.zeros(4) if state is None else np.asarray(state, dtype=float).copy()

    def output(self, u: np.ndarray) -> np.ndarray:
        """Outputs :data:`OUTPUTS` for the current state and input ``u``."""
        return self.c @ self.state + self.d @ np.asarray(u, dtype=float)

    def step(self, u: np.ndarray, u_next: np.ndarray | None = None) -> np.ndarray:
        """Outputs at the start of the step, then advance the state by one step.

        Parameters
        ----------
        u : array_like, shape (4,)
            ``[x, y, v_y, f_c]`` at the start of the step [m, m, m/s, N].
        u_next : array_like, shape (4,), optional
            Inputs at the end of the step, for the first-order-hold inputs;
            by default equal to ``u``.

        Returns
        -------
        numpy.ndarray, shape (6,)
            ``[F_x, F_y, x_c, x_r, x_t, P]`` at the start of the step.
        """
        u = np.asarray(u, dtype=float)
        du = np.zeros_like(u) if u_next is None else np.asarray(u_next, dtype=float) - u
        w = self.c @ self.state + self.d @ u
        self.state = self.ad @ self.state + self.bd @ u + self.bd1 @ du
        return w

    def simulate(self, u: np.ndarray) -> np.ndarray:
        """Run the model over an input sequence (batch form of :meth:`step`).

        Parameters
        ----------
        u : array_like, shape (n_steps, 4)
            Inputs at the step boundaries; first-order-hold inputs are
            interpolated towards the next row (the last row is held).

        Returns
        -------
        numpy.ndarray, shape (n_steps, 6)
            Outputs per step.
        """
        u = np.asarray(u, dtype=float)
        if u.ndim != 2 or u.shape[1] != 4:
            raise ParameterError(f'inputs must have shape (n, 4), got {u.shape}')
        out = np.empty((u.shape[0], self.c.shape[0]))
        du = np.zeros_like(u)
        du[:-1] = u[1:] - u[:-1]
        z = self.state
        for k in range(u.shape[0]):
            out[k] = self.c @ z + self.d @ u[k]
            z = self.ad @ z + self.bd @ u[k] + self.bd1 @ du[k]
        self.state = z
        return out
