"""The gain map: complex gain from the crank-speed harmonic to the chassis-force harmonic.

For each engine order ``k`` the map holds ``G_k(rpm, load)`` [N/(rad/s)] such
that the chassis-force phasor is ``F_k = G_k S_k``, with ``S_k = A_k exp(j phi_k)``
the crank-speed phasor of :mod:`acm_estimator.core.harmonics` (both referenced
to the cycle crank angle: ``x(theta) = |X| cos(k theta + arg X)``). Paper
Eqs. 23 and 25 make this gain a smooth function of the frequency and the
operating point; the map is measured, not modelled (in situ, Eqs. 26-27, or
from the simulator), and this package ships no numbers.

File format (YAML)
------------------
::

    # header comment (free text: what, how made)
    gain_map:
      orders: [2.0]                 # engine orders in the file [1]
      rpm_grid: [700, 1000, ...]    # strictly increasing [rev/min]
      load_grid: [0.0, 0.5, 1.0]    # strictly increasing, may be one value [1]
      gains:                        # one entry per order, in the order of `orders`
        - order: 2.0
          gain_real: [[...], ...]   # [rpm][load], N/(rad/s)
          gain_imag: [[...], ...]   # [rpm][load], N/(rad/s)
      metadata: {made_by: ..., ...} # how it was made (free mapping)

Interpolation
-------------
Bilinear in the real and imaginary parts. Why not magnitude and phase: the
real and imaginary parts are linear in the measured phasors, so interpolating
them is the same as interpolating the measurements; it needs no phase
unwrapping (which is ambiguous across a grid cell), and it stays well defined
where the gain is small and its phase meaningless. The cost is that between two
grid points whose phases differ by ``dphi`` the magnitude dips by up to
``1 - cos(dphi / 2)`` (1 % at 16 deg, 3.4 % at 30 deg), so a map should be
dense enough that neighbouring phases differ by less than about 20 deg;
:attr:`GainMap.max_phase_step_rad` tells a calibration tool whether its grid is.

Outside the grid the operating point is clamped to the edge when it lies within
the margin (``rpm_margin``, ``load_margin``) and reported outside beyond it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from acm_estimator.core.errors import GainMapError
from acm_model.params import load_yaml_section

__all__ = ['GainLookup', 'GainMap', 'load_gain_map', 'make_gain_map', 'save_gain_map']

FORMAT_HEADER = """\
# ACM gain map (acm_estimator.core.gain_map): complex gain G_k(rpm, load) from the
# crank-speed harmonic phasor S_k = A_k exp(j phi_k) [rad/s] to the chassis-force
# harmonic phasor F_k = G_k S_k [N] of engine order k; both referenced to the cycle
# crank angle theta (0 at cylinder-1 TDC of firing): x(theta) = |X| cos(k theta + arg X).
# gain_real / gain_imag: [rpm][load] lists, N/(rad/s); interpolated bilinearly in the
# real and imaginary parts. rpm_grid [rev/min] and load_grid [1] strictly increasing.
"""


@dataclass(frozen=True)
class GainLookup:
    """Result of :meth:`GainMap.lookup`.

    Attributes
    ----------
    gain : numpy.ndarray of complex
        Gain per requested order [N/(rad/s)]; NaN for an order not in the map
        and for every order when the point is outside the map.
    inside : bool
        False when the operating point is beyond the grid plus its margin
        (or the load is unknown and the map has more than one load).
    clamped : bool
        True when the point was outside the grid but within the margin.
    """

    gain: np.ndarray
    inside: bool
    clamped: bool


@dataclass(frozen=True, eq=False)
class GainMap:
    """A validated gain map (build with :func:`make_gain_map` or :func:`load_gain_map`).

    Attributes
    ----------
    orders : tuple of float
        Engine orders [1].
    rpm_grid : numpy.ndarray
        Speeds, strictly increasing [rev/min].
    load_grid : numpy.ndarray
        Loads, strictly increasing [1].
    gain : numpy.ndarray of complex
        ``gain[i_order, i_rpm, i_load]`` [N/(rad/s)].
    metadata : dict
        How the map was made.
    source : str
        File it was loaded from ('' if built in memory).
    """

    orders: tuple[float, ...]
    rpm_grid: np.ndarray
    load_grid: np.ndarray
    gain: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)
    source: str = ''

    def lookup(
        self,
        rpm: float,
        load: float,
        *,
        orders: Sequence[float] | None = None,
        rpm_margin: float = 100.0,
        load_margin: float = 0.05,
    ) -> GainLookup:
        """Gains at an operating point.

        Parameters
        ----------
        rpm : float
            Engine speed [rev/min].
        load : float
            Engine load [1]; NaN when unknown (accepted only by a one-load map).
        orders : sequence of float, optional
            Orders wanted; all of the map's by default.
        rpm_margin : float, optional
            Distance outside ``rpm_grid`` still clamped to its edge [rev/min].
        load_margin : float, optional
            Distance outside ``load_grid`` still clamped to its edge [1].

        Returns
        -------
        GainLookup
            The gains and whether the point is inside (or clamped).
        """
        want = tuple(float(k) for k in (self.orders if orders is None else orders))
        nan = np.full(len(want), np.nan + 1j * np.nan)
        rg, lg = self.rpm_grid, self.load_grid
        if not math.isfinite(rpm):
            return GainLookup(nan, False, False)
        if not math.isfinite(load):
            if lg.size != 1:
                return GainLookup(nan, False, False)
            load = float(lg[0])
        clamped = False
        r, ok_r, c_r = _clamp(float(rpm), rg, rpm_margin)
        q, ok_q, c_q = _clamp(float(load), lg, load_margin)
        if not (ok_r and ok_q):
            return GainLookup(nan, False, False)
        clamped = c_r or c_q
        i, fr = _cell(r, rg)
        j, fq = _cell(q, lg)
        g = self.gain
        i1, j1 = min(i + 1, rg.size - 1), min(j + 1, lg.size - 1)
        val = (
            (1 - fr) * (1 - fq) * g[:, i, j]
            + fr * (1 - fq) * g[:, i1, j]
            + (1 - fr) * fq * g[:, i, j1]
            + fr * fq * g[:, i1, j1]
        )
        out = nan.copy()
        for n, k in enumerate(want):
            for m, ko in enumerate(self.orders):
                if abs(k - ko) < 1e-9:
                    out[n] = val[m]
        return GainLookup(out, True, clamped)

    @property
    def max_phase_step_rad(self) -> float:
        """Largest phase difference between grid neighbours, over all orders [rad]."""
        g = self.gain
        steps = [0.0]
        for axis in (1, 2):
            if g.shape[axis] > 1:
                a = np.take(g, range(g.shape[axis] - 1), axis=axis)
                b = np.take(g, range(1, g.shape[axis]), axis=axis)
                with np.errstate(invalid='ignore'):
                    steps.append(float(np.nanmax(np.abs(np.angle(b / a)))))
        return max(steps)


def _clamp(x: float, grid: np.ndarray, margin: float) -> tuple[float, bool, bool]:
    lo, hi = float(grid[0]), float(grid[-1])
    if x < lo:
        return lo, lo - x <= margin, True
    if x > hi:
        return hi, x - hi <= margin, True
    return x, True, False


def _cell(x: float, grid: np.ndarray) -> tuple[int, float]:
    if grid.size == 1:
        return 0, 0.0
    i = int(np.clip(np.searchsorted(grid, x, side='right') - 1, 0, grid.size - 2))
    return i, (x - grid[i]) / (grid[i + 1] - grid[i])


def make_gain_map(
    orders: Sequence[float] | np.ndarray,
    rpm_grid: Sequence[float] | np.ndarray,
    load_grid: Sequence[float] | np.ndarray,
    gains: Sequence[Any] | np.ndarray,
    *,
    metadata: Mapping[str, Any] | None = None,
    origin: str = 'gain map',
    source: str = '',
) -> GainMap:
    """Build and validate a gain map.

    Parameters
    ----------
    orders : sequence of float
        Engine orders, positive and distinct [1].
    rpm_grid, load_grid : sequence of float
        Strictly increasing grids [rev/min], [1].
    gains : array_like of complex
        Shape ``(len(orders), len(rpm_grid), len(load_grid))`` [N/(rad/s)].
    metadata : mapping, optional
        How the map was made (kept and written with it).
    origin : str, optional
        Name used in error messages.

    Raises
    ------
    GainMapError
        One line naming ``origin`` and the problem.
    """
    ords = _numbers(orders, 'orders', origin)
    if not ords or any(k <= 0 for k in ords) or len(set(ords)) != len(ords):
        raise GainMapError(f'{origin}: orders must be distinct positive numbers, got {ords!r}')
    rg = _grid(rpm_grid, 'rpm_grid', origin)
    lg = _grid(load_grid, 'load_grid', origin)
    g = np.asarray(gains, dtype=complex)
    want = (len(ords), rg.size, lg.size)
    if g.shape != want:
        raise GainMapError(
            f'{origin}: gains have shape {g.shape}, expected {want} (orders, rpm_grid, load_grid)'
        )
    if not np.all(np.isfinite(g)):
        raise GainMapError(f'{origin}: gains must be finite')
    return GainMap(tuple(ords), rg, lg, g, dict(metadata or {}), source)


def _grid(values: Any, name: str, origin: str) -> np.ndarray:
    grid = np.array(_numbers(values, name, origin))
    if grid.size == 0:
        raise GainMapError(f'{origin}: {name} is empty')
    bad = np.flatnonzero(np.diff(grid) <= 0)
    if bad.size:
        i = int(bad[0])
        raise GainMapError(
            f'{origin}: {name} must be strictly increasing (got {grid[i + 1]:g} after {grid[i]:g})'
        )
    if name == 'rpm_grid' and grid[0] <= 0:
        raise GainMapError(f'{origin}: rpm_grid must be positive, got {grid[0]:g}')
    return grid


def _numbers(values: Any, name: str, origin: str) -> list[float]:
    if isinstance(values, str | bytes) or not isinstance(values, Sequence | np.ndarray):
        raise GainMapError(f'{origin}: {name} must be a list of numbers, got {values!r}')
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise GainMapError(f'{origin}: {name} must hold numbers, got {v!r}')
        if not math.isfinite(float(v)):
            raise GainMapError(f'{origin}: {name} must hold finite numbers, got {v!r}')
        out.append(float(v))
    return out


def _matrix(values: Any, name: str, shape: tuple[int, int], origin: str) -> np.ndarray:
    if not isinstance(values, list) or len(values) != shape[0]:
        raise GainMapError(f'{origin}: {name} must be a list of {shape[0]} rows (one per rpm)')
    rows = []
    for i, row in enumerate(values):
        if not isinstance(row, list) or len(row) != shape[1]:
            raise GainMapError(
                f'{origin}: {name}[{i}] must be a list of {shape[1]} numbers (one per load)'
            )
        rows.append(_numbers(row, f'{name}[{i}]', origin))
    return np.array(rows, dtype=float)


_KEYS = ('orders', 'rpm_grid', 'load_grid', 'gains', 'metadata')


def load_gain_map(path: str | Path) -> GainMap:
    """Read a gain map file.

    Parameters
    ----------
    path : str or Path
        The YAML file (format in the module docstring).

    Raises
    ------
    GainMapError
        One line naming the file and the problem: missing, not YAML, a key
        missing or unknown, a grid not strictly increasing, a table of the
        wrong shape or with a non-number.
    """
    path = Path(path)
    origin = str(path)
    m = load_yaml_section(path, 'gain_map', error=GainMapError)
    for key in ('orders', 'rpm_grid', 'load_grid', 'gains'):
        if key not in m:
            raise GainMapError(f'{origin}: missing key {key!r}')
    unknown = sorted(set(m) - set(_KEYS))
    if unknown:
        raise GainMapError(f'{origin}: unknown key {unknown[0]!r}')
    ords = _numbers(m['orders'], 'orders', origin)
    rg = _grid(m['rpm_grid'], 'rpm_grid', origin)
    lg = _grid(m['load_grid'], 'load_grid', origin)
    entries = m['gains']
    if not isinstance(entries, list) or len(entries) != len(ords):
        raise GainMapError(
            f'{origin}: gains must be a list with one entry per order ({len(ords)})'
        )
    tables = []
    for n, (k, ent) in enumerate(zip(ords, entries, strict=True)):
        if not isinstance(ent, dict):
            raise GainMapError(f'{origin}: gains[{n}] must be a mapping')
        for key in ('order', 'gain_real', 'gain_imag'):
            if key not in ent:
                raise GainMapError(f'{origin}: gains[{n}] is missing {key!r}')
        extra = sorted(set(ent) - {'order', 'gain_real', 'gain_imag'})
        if extra:
            raise GainMapError(f'{origin}: gains[{n}] has unknown key {extra[0]!r}')
        ko = ent['order']
        if isinstance(ko, bool) or not isinstance(ko, int | float) or abs(ko - k) > 1e-9:
            raise GainMapError(f'{origin}: gains[{n}].order is {ko!r}, orders[{n}] is {k:g}')
        shape = (len(rg), len(lg))
        re = _matrix(ent['gain_real'], f'gains[{n}].gain_real', shape, origin)
        im = _matrix(ent['gain_imag'], f'gains[{n}].gain_imag', shape, origin)
        tables.append(re + 1j * im)
    meta = m.get('metadata') or {}
    if not isinstance(meta, dict):
        raise GainMapError(f'{origin}: metadata must be a mapping')
    return make_gain_map(
        ords,
        rg,
        lg,
        np.array(tables) if tables else np.zeros((0, 0, 0)),
        metadata=meta,
        origin=origin,
        source=origin,
    )


def save_gain_map(gain_map: GainMap, path: str | Path, *, header: str = '') -> None:
    """Write ``gain_map`` in the file format of :func:`load_gain_map`.

    Parameters
    ----------
    gain_map : GainMap
        The map.
    path : str or Path
        File to write (replaced).
    header : str, optional
        More comment lines for the header (how the map was made); '# ' is
        added where missing.
    """
    lines = FORMAT_HEADER.splitlines()
    for line in header.splitlines():
        lines.append(line if line.startswith('#') else '# ' + line)
    body = {
        'orders': [float(k) for k in gain_map.orders],
        'rpm_grid': [float(v) for v in gain_map.rpm_grid],
        'load_grid': [float(v) for v in gain_map.load_grid],
        'gains': [
            {
                'order': float(k),
                'gain_real': [[float(v) for v in row] for row in gain_map.gain[n].real],
                'gain_imag': [[float(v) for v in row] for row in gain_map.gain[n].imag],
            }
            for n, k in enumerate(gain_map.orders)
        ],
        'metadata': _plain(gain_map.metadata),
    }
    text = yaml.safe_dump({'gain_map': body}, default_flow_style=None, sort_keys=False, width=99)
    Path(path).write_text('\n'.join(lines) + '\n' + text, encoding='utf-8')


def _plain(value: Any) -> Any:
    """Metadata as YAML-safe builtins (numpy scalars and tuples converted)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
