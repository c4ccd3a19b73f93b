"""1/3-octave bands of the chassis force: exact band edges, band RMS, the table, the goal.

Welch PSD of the off and of the on force (one segment length for both),
integrated over the exact base-10 band edges; see :mod:`acm_tools.report`
for the definitions.
"""

from __future__ import annotations

import math

import numpy as np

from acm_tools.orders import SpectrumAccumulator, db
from acm_tools.report.model import LEVEL_FLOOR_N, THIRD_OCTAVE_CENTRES_HZ, BagReport

__all__ = [
    'band_goal',
    'band_rms',
    'change_spread_db',
    'psd_n2_per_hz',
    'third_octave_edges_hz',
    'third_octave_table',
    'welch_band_dof',
]


def third_octave_edges_hz(centre_hz: float) -> tuple[float, float]:
    """Exact edges of the base-10 1/3-octave band with nominal centre ``centre_hz`` [Hz].

    Parameters
    ----------
    centre_hz : float
        IEC 61260-1 nominal centre frequency (5, 6.3, 8, ..., 2000) [Hz].

    Returns
    -------
    (lower, upper) : tuple of float
        ``fm 10**(-1/20)`` and ``fm 10**(1/20)`` with the exact mid-band
        frequency ``fm = 1000 * 10**(n/10)`` nearest the nominal one [Hz];
        neighbouring bands share their edges.
    """
    n = round(10.0 * math.log10(centre_hz / 1000.0))
    fm = 1000.0 * 10.0 ** (n / 10.0)
    return fm * 10.0 ** (-1.0 / 20.0), fm * 10.0 ** (1.0 / 20.0)


def band_rms(freqs_hz: np.ndarray, psd: np.ndarray, lower_hz: float, upper_hz: float) -> float:
    """RMS of a one-sided PSD integrated over ``lower_hz .. upper_hz`` [unit of the signal].

    Parameters
    ----------
    freqs_hz : array
        Equally spaced bin frequencies from 0 [Hz].
    psd : array
        One-sided power spectral density per bin [unit**2 / Hz].
    lower_hz, upper_hz : float
        Band edges [Hz].

    Notes
    -----
    Bin ``k`` stands for ``f_k - df/2 .. f_k + df/2`` and counts with the part
    of that interval inside the band, so the edges are exact, not rounded to
    bins.
    """
    f = np.asarray(freqs_hz, dtype=float)
    if f.size < 2:
        return float('nan')
    df = f[1] - f[0]
    overlap = np.clip(
        np.minimum(f + df / 2, upper_hz) - np.maximum(f - df / 2, lower_hz), 0.0, None
    )
    return math.sqrt(max(0.0, float(np.sum(np.asarray(psd, dtype=float) * overlap))))


def welch_band_dof(segments: int, band_bins: float) -> float:
    """Equivalent degrees of freedom of a band level from Hann segments at 50 % overlap [1].

    Parameters
    ----------
    segments : int
        Welch segments averaged, ``K`` >= 1.
    band_bins : float
        Band width over the bin spacing, ``B`` (not rounded) [1].

    Notes
    -----
    For noise-like content (the roll mode's response to random combustion, not
    an order line, whose level does not scatter). One bin's periodogram average
    has ``36 K^2 / (19 K - 1)`` degrees of freedom (Hann, 50 % overlap; Welch
    1967). Neighbouring bins of a Hann window are correlated: the power
    correlation is 4/9 one bin apart and 1/36 two apart, so a sum over ``B`` bins
    has ``B / (1 + 2 (4/9) (B - 1) / B + 2 (1/36) (B - 2) / B)`` times as many
    (for large ``B`` about ``B / 1.94``), and never fewer than one bin's.
    """
    k = max(1, int(segments))
    per_bin = 36.0 * k * k / (19.0 * k - 1.0)
    b = max(1.0, float(band_bins))
    corr = 1.0 + 2.0 * (4.0 / 9.0) * (b - 1.0) / b + 2.0 * (1.0 / 36.0) * max(b - 2.0, 0.0) / b
    return per_bin * max(1.0, b / corr)


def change_spread_db(dof_off: float, dof_on: float, *, level: float = 0.9) -> float:
    """The change of a noise band two windows can show with nothing changed [dB].

    ``10 log10`` of the ``(1 + level) / 2`` quantile of the F distribution with
    ``(dof_on, dof_off)`` degrees of freedom: the ratio of two independent band
    powers of the same true level exceeds it with probability ``(1 - level) / 2``
    (90 % two-sided by default). A band change below it can be the difference of
    the windows alone.
    """
    from scipy.stats import f as f_dist

    return 10.0 * math.log10(float(f_dist.ppf(0.5 + 0.5 * level, dof_on, dof_off)))


def psd_n2_per_hz(acc: SpectrumAccumulator) -> np.ndarray:
    """One-sided PSD [N**2 / Hz] from a :class:`SpectrumAccumulator`'s amplitude spectrum.

    The accumulator scales a bin as ``2 |X| / sum w`` (peak amplitude), the
    density is ``2 |X|**2 / (fs sum w**2)``: ``amp**2 (sum w)**2 / (2 fs sum w**2)``.
    """
    w = np.hanning(acc.n)
    return acc.amplitude**2 * float(w.sum()) ** 2 / (2.0 * acc.rate_hz * float(np.sum(w * w)))


def third_octave_table(spectra: dict, rate_hz: float) -> list[dict]:
    """Rows ``centre_hz, lower_hz, upper_hz, off_n_rms, on_n_rms, change_db, spread_db``.

    Bands above the Nyquist frequency (half ``rate_hz`` [Hz]) are left out; a
    state without a Welch segment has None levels; ``change_db`` is
    ``20 log10(on / off)`` with levels below 1e-9 N counted as 1e-9 N [dB];
    ``spread_db`` is the change the two windows alone can show for noise-like
    content (:func:`change_spread_db` of :func:`welch_band_dof`), None without
    segments in both.
    """
    psd = {s: (psd_n2_per_hz(a) if a.segments else None) for s, a in spectra.items()}
    freqs = spectra['off'].frequencies_hz
    rows = []
    for fc in THIRD_OCTAVE_CENTRES_HZ:
        lo, hi = third_octave_edges_hz(fc)
        if hi > rate_hz / 2:
            continue
        lv = {s: (band_rms(freqs, p, lo, hi) if p is not None else None) for s, p in psd.items()}
        change = spread = None
        if lv['off'] is not None and lv['on'] is not None:
            change = db(max(lv['on'], LEVEL_FLOOR_N) / max(lv['off'], LEVEL_FLOOR_N))
            bins = (hi - lo) / (freqs[1] - freqs[0])
            spread = change_spread_db(
                welch_band_dof(spectra['off'].segments, bins),
                welch_band_dof(spectra['on'].segments, bins),
            )
        rows.append(
            {
                'centre_hz': fc,
                'lower_hz': lo,
                'upper_hz': hi,
                'off_n_rms': lv['off'],
                'on_n_rms': lv['on'],
                'change_db': change,
                'spread_db': spread,
            }
        )
    return rows


def band_goal(rep: BagReport) -> None:
    """The largest change among bands whose ACM-on level exceeds the floor, into ``rep``."""
    counted = [
        r
        for r in rep.third_octave
        if r['on_n_rms'] is not None
        and r['change_db'] is not None
        and r['on_n_rms'] > rep.band_floor_n
        and math.isfinite(r['change_db'])
    ]
    if counted:
        worst = max(counted, key=lambda r: r['change_db'])
        rep.worst_band_rise_db = worst['change_db']
        rep.worst_band_centre_hz = worst['centre_hz']
        rep.band_goal_met = bool(worst['change_db'] <= rep.band_rise_limit_db)
        rep.bands_raised_beyond_spread_hz = [
            r['centre_hz']
            for r in counted
            if r['change_db'] > rep.band_rise_limit_db
            and r.get('spread_db') is not None
            and r['change_db'] > r['spread_db']
        ]
    elif any(r['change_db'] is not None for r in rep.third_octave):
        rep.band_goal_met = True  # no band above the floor: none raised above it
