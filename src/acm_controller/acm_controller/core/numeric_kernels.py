"""The controller's per-block numerics as compiled kernels (numba; see :mod:`.kernels`).

Each function here is the loop form of a numpy expression of the cores that call
it (:mod:`acm_controller.core.runner_sense`, :mod:`acm_controller.core.force`,
:mod:`acm_controller.core.flux_drive`);
the docstrings name the equations. Arrays are float64 (complex128 for phasors),
``(2, n)`` for the two coils.
"""

from __future__ import annotations

import math

import numpy as np

from acm_controller.core.kernels import entry, kernel

__all__ = [
    'fit_gaps',
    'hand_over_peaks',
    'harmonic_means',
    'harmonic_sum',
    'integrate_flux',
    'runner_positions',
    'track_voltage_limited',
]


@entry(error_model='numpy')
def harmonic_sum(orders, phasors, theta, out):
    """``out[s] = sum_k Re(Z_k e^{j k theta_s})`` (``out`` of ``theta``'s size)."""
    for s in range(theta.size):
        out[s] = 0.0
    for j in range(orders.size):
        k = orders[j]
        zr = phasors[j].real
        zi = phasors[j].imag
        for s in range(theta.size):
            a = k * theta[s]
            out[s] += zr * math.cos(a) - zi * math.sin(a)


@entry(error_model='numpy')
def integrate_flux(v, i, dt, r, flux0, lam, q):
    """Flux linkage and charge of both coils over a block, from ``d lambda/dt = v - R i``.

    ``q[k, s]``: the trapezoid integral of the current from the first sample [C];
    ``lam[k, s] = flux0[k] + sum(v[k, :s] dt) - r[k] q[k, s]`` [Wb] (v is a period
    mean, as the amplifier's integrating ADC reports it).
    """
    n = v.shape[1]
    for k in range(2):
        qk = 0.0
        inc = 0.0
        q[k, 0] = 0.0
        lam[k, 0] = flux0[k]
        for s in range(1, n):
            qk += 0.5 * (i[k, s - 1] + i[k, s]) * dt
            inc += v[k, s - 1] * dt
            q[k, s] = qk
            lam[k, s] = flux0[k] + (inc - r[k] * qk)


@kernel(error_model='numpy')
def _solve5(a, b, x):
    """``a x = b`` for a 5x5 system by Gaussian elimination with partial pivoting.

    ``a`` and ``b`` are overwritten; False when a pivot is zero (singular).
    """
    m = 5
    for c in range(m):
        piv = c
        for rr in range(c + 1, m):
            if abs(a[rr, c]) > abs(a[piv, c]):
                piv = rr
        if a[piv, c] == 0.0 or not math.isfinite(a[piv, c]):
            return False
        if piv != c:
            for cc in range(m):
                t = a[c, cc]
                a[c, cc] = a[piv, cc]
                a[piv, cc] = t
            t = b[c]
            b[c] = b[piv]
            b[piv] = t
        for rr in range(c + 1, m):
            f = a[rr, c] / a[c, c]
            for cc in range(c, m):
                a[rr, cc] -= f * a[c, cc]
            b[rr] -= f * b[c]
    for c in range(m - 1, -1, -1):
        acc = b[c]
        for cc in range(c + 1, m):
            acc -= a[c, cc] * x[cc]
        x[c] = acc / a[c, c]
    return True


@entry(error_model='numpy')
def fit_gaps(lam, q, i, min_current_a, c, g0, steps, prior_rel, gap_tol, p):
    """Gauss-Newton fit that makes the two coils' gaps complementary; the RMS residual [m].

    Over the samples where both currents exceed ``min_current_a``, finds
    ``p = (e_1, e_2, dR_1, dR_2, dC/C)`` with gaps
    ``g_k = (1 + p_4) C i_k / (lam_k + e_k - dR_k q_k)`` such that
    ``g_1 + g_2 = 2 g_0``; each sample weighted by the inverse of its gap sum's
    sensitivity to an additive flux error, a weak prior (``prior_rel`` of the
    normal matrix's diagonal) on ``p = 0``. Stops when the largest gap correction
    of a step is below ``gap_tol`` [m], or after ``steps`` steps. A start that makes
    a flux <= 0 falls back to the integrated flux for that step. Writes ``p``;
    returns NaN if the normal equations are singular.
    """
    n = lam.shape[1]
    m = 0
    for s in range(n):
        if i[0, s] > min_current_a and i[1, s] > min_current_a:
            m += 1
    idx = np.empty(m, dtype=np.int64)
    m = 0
    for s in range(n):
        if i[0, s] > min_current_a and i[1, s] > min_current_a:
            idx[m] = s
            m += 1
    rows = np.empty((m, 5))
    ata = np.empty((5, 5))
    atb = np.empty(5)
    step = np.empty(5)
    for j in range(5):
        p[j] = 0.0
    for _ in range(steps):
        clamp = False
        for t in range(m):
            s = idx[t]
            if (lam[0, s] + p[0] - p[2] * q[0, s] <= 0.0) or (
                lam[1, s] + p[1] - p[3] * q[1, s] <= 0.0
            ):
                clamp = True
                break
        if clamp:
            for j in range(5):
                p[j] = 0.0
        for a in range(5):
            atb[a] = 0.0
            for b in range(5):
                ata[a, b] = 0.0
        scale = (1.0 + p[4]) * c
        for t in range(m):
            s = idx[t]
            if clamp:
                l1 = max(lam[0, s], 1e-12)
                l2 = max(lam[1, s], 1e-12)
            else:
                l1 = lam[0, s] + p[0] - p[2] * q[0, s]
                l2 = lam[1, s] + p[1] - p[3] * q[1, s]
            ga = scale * i[0, s] / l1
            gb = scale * i[1, s] / l2
            res = ga + gb - 2.0 * g0
            da = -ga / l1
            db = -gb / l2
            sw = 1.0 / math.sqrt(da * da + db * db)
            rows[t, 0] = da
            rows[t, 1] = db
            rows[t, 2] = -da * q[0, s]
            rows[t, 3] = -db * q[1, s]
            rows[t, 4] = (ga + gb) / (1.0 + p[4])
            rs = res * sw
            for a in range(5):
                wa = rows[t, a] * sw
                atb[a] -= wa * rs
                for b in range(a, 5):
                    ata[a, b] += wa * rows[t, b] * sw
        for a in range(5):
            for b in range(a):
                ata[a, b] = ata[b, a]
        for a in range(5):
            ata[a, a] += prior_rel * ata[a, a] + 1e-30
        if not _solve5(ata, atb, step):
            return math.nan
        for j in range(5):
            p[j] += step[j]
        biggest = 0.0
        for t in range(m):
            d = 0.0
            for j in range(5):
                d += rows[t, j] * step[j]
            biggest = max(biggest, abs(d))
        if biggest < gap_tol:
            break
    acc = 0.0
    scale = (1.0 + p[4]) * c
    for t in range(m):
        s = idx[t]
        ga = scale * i[0, s] / (lam[0, s] + p[0] - p[2] * q[0, s])
        gb = scale * i[1, s] / (lam[1, s] + p[1] - p[3] * q[1, s])
        r = ga + gb - 2.0 * g0
        acc += r * r
    return math.sqrt(acc / m) if m else math.nan


@entry(error_model='numpy')
def runner_positions(lam, q, i, p, c_block, g0, position_current_a, x, lam_end):
    """Runner displacement from both coils' gaps, with the fitted constants ``p``.

    The corrected flux ``lam_k + e_k - dR_k q_k`` gives each coil's gap
    ``g_k = c_block i_k / lam_k``; ``x = g_0 - g_1 = g_2 - g_0``, weighted by ``i_k^2``
    where ``i_k`` exceeds ``position_current_a`` [A]; NaN where neither coil counts or
    a counted gap is not finite and positive. Writes ``x`` [m] and the corrected flux
    at the last sample ``lam_end`` [Wb].
    """
    n = lam.shape[1]
    for s in range(n):
        l1 = lam[0, s] + p[0] - p[2] * q[0, s]
        l2 = lam[1, s] + p[1] - p[3] * q[1, s]
        ga = c_block * i[0, s] / l1
        gb = c_block * i[1, s] / l2
        xa = g0 - ga
        xb = gb - g0
        wa = i[0, s] * i[0, s] if i[0, s] > position_current_a else 0.0
        wb = i[1, s] * i[1, s] if i[1, s] > position_current_a else 0.0
        ok = wa + wb > 0.0
        if wa > 0.0 and not (math.isfinite(xa) and ga > 0.0):
            ok = False
        if wb > 0.0 and not (math.isfinite(xb) and gb > 0.0):
            ok = False
        num = 0.0
        if wa > 0.0:
            num += wa * xa
        if wb > 0.0:
            num += wb * xb
        x[s] = num / (wa + wb) if ok else math.nan
        if s == n - 1:
            lam_end[0] = l1
            lam_end[1] = l2


@entry(error_model='numpy')
def harmonic_means(orders, r, theta, out):
    """``out[j] = mean_s(r_s e^{-j k_j theta_s})`` (complex; ``mean(r)`` for order 0)."""
    n = r.size
    for j in range(orders.size):
        k = orders[j]
        re = 0.0
        im = 0.0
        for s in range(n):
            a = k * theta[s]
            re += r[s] * math.cos(a)
            im -= r[s] * math.sin(a)
        out[j] = complex(re / n, im / n)


@entry(error_model='numpy')
def hand_over_peaks(force, g1, g2, dt, b, flux_constant, r, out):
    """Peak coil voltage and current of the flux split of ``force`` with hand-over ``b``.

    The loop form of the flux drive's reference evaluation
    (:func:`acm_controller.core.flux_drive.hand_over_needs_reference`, on
    :func:`acm_model.actuator.flux_for_force` and ``coil_current_from_flux``), the same
    operations in the same order: ``lambda_{1,2} = sqrt(Lambda max(hypot(f, b) +- f, 0))``,
    ``i_k = lambda_k g_k / Lambda``, ``v_k = R i_k[s] + (lambda_k[s+1] - lambda_k[s]) / dt``.
    ``out[0]``: the peak ``|v|`` of both coils [V]; ``out[1]``: the peak current [A].
    """
    peak_v = 0.0
    peak_i = 0.0
    p1 = 0.0
    p2 = 0.0
    pi1 = 0.0
    pi2 = 0.0
    for s in range(force.size):
        f = force[s]
        root = math.hypot(f, b)
        l1 = math.sqrt(flux_constant * max(root + f, 0.0))
        l2 = math.sqrt(flux_constant * max(root - f, 0.0))
        i1 = l1 * g1[s] / flux_constant
        i2 = l2 * g2[s] / flux_constant
        peak_i = max(peak_i, i1, i2)
        if s > 0:
            v1 = r * pi1 + (l1 - p1) / dt
            v2 = r * pi2 + (l2 - p2) / dt
            peak_v = max(peak_v, abs(v1), abs(v2))
        p1 = l1
        p2 = l2
        pi1 = i1
        pi2 = i2
    out[0] = peak_v
    out[1] = peak_i


@entry(error_model='numpy')
def track_voltage_limited(ref, gap, dt, r_over, vmax, lam0, out):
    """Fastest tracking of the flux reference ``ref`` by a voltage-limited coil [Wb].

    ``out[0] = lam0``; per step ``drop = (R / Lambda) lambda g``, ``v = clip(drop +
    (ref[k+1] - lambda) / dt, +-vmax)``, ``lambda += (v - drop) dt``, kept >= 0
    (:func:`acm_controller.core.flux_drive.track_voltage_limited`).
    """
    lam = lam0
    out[0] = lam
    for k in range(ref.size - 1):
        drop = r_over * lam * gap[k]
        v = drop + (ref[k + 1] - lam) / dt
        v = vmax if v > vmax else (-vmax if v < -vmax else v)
        lam = lam + (v - drop) * dt
        lam = 0.0 if lam < 0.0 else lam
        out[k + 1] = lam
