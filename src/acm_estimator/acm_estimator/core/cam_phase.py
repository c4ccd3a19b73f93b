"""The cam phase of the crank decoder: which of the two revolutions of the cycle is which.

The crank wheel repeats every revolution, the cycle every two; the cam edge (one
per 720 deg, at cycle angle ``cam_edge_angle_deg``) tells the two revolutions
apart. Cam edges wait (:class:`CamPhase`) until the tooth count has passed them;
each is then placed on the count angle ``c`` by linear interpolation between the
two accepted tooth edges around it, and of the two revolution offsets ``o`` the
one that puts its cycle angle ``c + tooth0 + 2 pi o`` nearest the nominal cam
angle is taken, if within ``cam_tolerance_deg`` (:func:`cam_revolution`); an
edge further than that from both is spurious and ignored. The first placed edge
fixes ``o``; a later one giving the other offset contradicts the count (the
decoder then drops the lock). While locked, a cycle without a cam edge is
counted as missing but keeps the lock.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ['CamPhase', 'cam_revolution', 'wrap']

TWO_PI = 2.0 * math.pi
FOUR_PI = 4.0 * math.pi


def wrap(x: float, period: float) -> float:
    """``x`` wrapped into (-period/2, period/2]."""
    return x - period * math.floor(x / period + 0.5)


def cam_revolution(
    c_cam_rad: float, *, tooth0_rad: float, cam_rad: float, tolerance_rad: float
) -> int | None:
    """The revolution offset a cam edge gives, or None for a spurious edge.

    Parameters
    ----------
    c_cam_rad : float
        Count angle of the cam edge (from tooth 0 of revolution 0) [rad].
    tooth0_rad : float
        Revolution angle of tooth 0 [rad].
    cam_rad : float
        Nominal cycle angle of the cam edge [rad].
    tolerance_rad : float
        Largest deviation of the cam edge from its nominal angle [rad].

    Returns
    -------
    int or None
        ``o`` in {0, 1} that puts the cycle angle ``c + tooth0 + 2 pi o`` of the
        edge nearest ``cam_rad`` (mod 4 pi); None when even the nearer is further
        than ``tolerance_rad``.
    """
    d0 = wrap(tooth0_rad + c_cam_rad - cam_rad, FOUR_PI)
    d1 = wrap(d0 + TWO_PI, FOUR_PI)
    o, d = (0, d0) if abs(d0) <= abs(d1) else (1, d1)
    if abs(d) > tolerance_rad:
        return None
    return o


class CamPhase:
    """Cam edges waiting for the tooth count, and the revolution offset the placed ones gave.

    Parameters
    ----------
    tooth0_rad : float
        Revolution angle of tooth 0 [rad].
    cam_rad : float
        Nominal cycle angle of the cam edge [rad].
    tolerance_rad : float
        Largest deviation of a cam edge from ``cam_rad`` [rad].

    Attributes
    ----------
    pending_ns : list of int
        Cam edge times not placed yet [ns], ascending.
    offset : int or None
        Revolution offset ``o`` of the placed edges; None before the first one.
    c_last_rad : float or None
        Count angle of the last placed cam edge (advanced by 4 pi for each
        cycle found missing) [rad]; None before the first one.
    """

    def __init__(self, *, tooth0_rad: float, cam_rad: float, tolerance_rad: float) -> None:
        self._tooth0 = tooth0_rad
        self._cam = cam_rad
        self._tol = tolerance_rad
        self.pending_ns: list[int] = []
        self.offset: int | None = None
        self.c_last_rad: float | None = None

    def clear(self) -> None:
        """Forget everything, the pending edges too."""
        self.pending_ns = []
        self.forget()

    def forget(self) -> None:
        """Forget the offset and the last placed edge (the count they refer to is gone)."""
        self.offset = None
        self.c_last_rad = None

    def add(self, edges_ns: np.ndarray) -> None:
        """Queue a block's cam edge times [ns] (ascending, after the pending ones)."""
        self.pending_ns.extend(int(x) for x in edges_ns)

    def drop_before(self, t_ns: int) -> None:
        """Drop the pending edges before ``t_ns`` [ns] (they can never be placed)."""
        self.pending_ns = [c for c in self.pending_ns if c >= t_ns]

    def place(self, t0_ns: int, c0_rad: float, t1_ns: int, c1_rad: float) -> tuple[int, bool]:
        """Place the pending edges that fall between two accepted tooth edges.

        Parameters
        ----------
        t0_ns, t1_ns : int
            Times of the two tooth edges [ns], ``t0_ns < t1_ns``.
        c0_rad, c1_rad : float
            Their count angles [rad].

        Returns
        -------
        spurious : int
            Edges ignored as spurious [1].
        mismatch : bool
            True when an edge gave the other offset than the earlier ones; the
            placing stops there and every edge stays pending.
        """
        spurious = 0
        if not self.pending_ns:
            return spurious, False
        keep = []
        for tc in self.pending_ns:
            if tc >= t1_ns:
                keep.append(tc)
            elif tc >= t0_ns:
                c_cam = c0_rad + (c1_rad - c0_rad) * (tc - t0_ns) / (t1_ns - t0_ns)
                o = cam_revolution(
                    c_cam, tooth0_rad=self._tooth0, cam_rad=self._cam, tolerance_rad=self._tol
                )
                if o is None:
                    spurious += 1
                elif self.offset is None:
                    self.offset = o
                    self.c_last_rad = c_cam
                elif o != self.offset:
                    return spurious, True
                else:
                    self.c_last_rad = c_cam
        self.pending_ns = keep
        return spurious, False

    def missed_cycle(self, c_rad: float) -> bool:
        """True when the count at ``c_rad`` [rad] has passed a cycle without a cam edge.

        The expected position then moves on by a cycle, so each missing cycle is
        reported once.
        """
        if self.c_last_rad is not None and c_rad - self.c_last_rad > (FOUR_PI + 2.0 * self._tol):
            self.c_last_rad += FOUR_PI
            return True
        return False
