"""``acm-report``: what the ACM did, from a bag: figures and a short summary.

Usage::

    acm-report BAG [--out DIR] [--on-at S] [--settle S] [--frame-s S] [--long-frame-s S]
               [--cylinders N] [--namespace NS] [--topic TOPIC] [--baseline OFF_BAG]

BAG is a rosbag2 folder (MCAP storage) or a plain ``.mcap`` file (Foxglove, ``mcap``
tools, another recorder: its summary lists the topics). Writes into DIR (default
``<BAG>_report`` beside the bag):

``force_time.png``
    The chassis force ``/lab/transmitted_force`` over time with the ACM off
    and on (time 0: ACM on), a zoom on the switch-on, and the firing-order and
    RMS levels per frame (the paper's Fig. 18 c).
``force_spectrum.png``
    Its amplitude spectrum in dB re 1 N, ACM off and on, firing order marked
    (Fig. 18 d).
``order_vs_rpm.png``
    For a run-up (crank speed spanning 200 rpm or more): the firing-order cut
    and the overall level against rpm.
``campbell.png``
    For a run-up: the Campbell diagram, the force's amplitude spectrum (dB re
    1 N, frames of 0.2 s overlapping by half, Hann, 5 Hz resolution, up to the 8th
    order at the top speed) against the crank speed at each frame's middle, the
    orders 0.5, 1, 2, 4 and 6 drawn on it and the switch-on marked.
``frf.png``, ``frf.csv``
    When the bag has ``/lab/engine_displacement`` (the exciter's or the engine's
    motion at the mount): the measured frequency response from it to the chassis
    force, ``|F / X|`` [N/m] as the H1 estimate with its coherence, ACM off and on
    (Welch, 1 s Hann segments overlapping by half, the displacement interpolated
    onto the force's samples), beside the datasheet model's ``|K_yx|`` (chassis
    fixed); :mod:`acm_tools.report.frf`.
``harmonic_estimate.png``
    When the bag has ``/acm/harmonic``: estimated against measured amplitude
    and phase of the firing harmonic.
``third_octave.png``
    The 1/3-octave band levels of the chassis force (5 Hz .. 2 kHz), ACM off
    and on, and the change per band in dB.
``summary.md``, ``report.json``, ``frames.csv``
    The numbers: firing-order and RMS reduction in dB, their median and worst
    1 s frame over the ACM-on part, the 1/3-octave table, the estimator's
    errors, and the per-frame values they come from (every figure with the
    window it is over). ``estimated_orders``: every order ``/acm/harmonic``
    estimates (the firing order and any other the estimator was given), each
    tracked through the force as the firing order is, with its level off and
    on, its reduction and its estimate's amplitude and phase error (ACM off);
    ``summary.md`` tables them when there are several.

Definitions (all computable from the bag alone; :mod:`acm_tools.orders`):
``t_on`` is ``--on-at`` seconds after the first force sample, or else the
``start_time_ns`` of the first enabled ``/acm/coil_command``. "Off" is the
force before ``t_on``, "on" the force from ``t_on + settle`` (default 0.5 s,
the controller's transient is left out). The force is cut into frames of
``--frame-s`` (0.5 s); a frame counts for a state when it lies wholly inside
it. Per frame the firing order (order ``z / 2``, followed through the crank
speed from ``/engine/cas``, else from ``/acm/harmonic``) is measured by a
Hann-windowed projection, and the AC RMS. A state's order level is the RMS of
its frames' order amplitudes, its RMS the root of their mean square, and the
reductions are ``20 log10(off / on)``.

A long run is judged by frames of ``--long-frame-s`` (1 s): every such frame
wholly inside "on" gets its own reduction ``20 log10(off / frame)`` against
the off level above (firing order and RMS alike); the report gives the
median and the worst (smallest) of them, and when the worst frame was.

The 1/3-octave table: Welch PSD (Hann, 50 % overlap, one segment length for
off and on, at most 4 s and at most half the shorter state) of the off and
of the on force, integrated over the exact band edges ``fm 10**(-1/20) ..
fm 10**(1/20)`` with ``fm = 1000 * 10**(n/10)`` Hz (bins weighted by their
overlap with the band), for the IEC 61260 base-10 nominal centres 5 Hz .. 2
kHz; per band the RMS force off and on and ``change_db = 20 log10(on /
off)`` (positive: the ACM raised the band). The goal "no band above 0.03 N
RMS raised by more than 1 dB" is checked over the bands whose ACM-on level
exceeds 0.03 N RMS (``worst_band_rise_db``, ``band_goal_met``). The off and
on windows are different stretches of the run, so a band of noise-like content
(the roll mode's response to random combustion) changes between them with
nothing changed: ``spread_db`` is the change two windows of the same level
exceed with 5 % probability (F distribution of the two band powers, their
degrees of freedom from the segments and the band width,
:func:`acm_tools.report.bands.welch_band_dof`), and
``bands_raised_beyond_spread_hz`` lists the bands raised beyond the limit and
beyond their spread. Order lines do not scatter so: for them the spread is
conservative.

Times in ``report.json`` and the summary (``*_window_*``, ``*_t_s``) are
seconds after the first force sample, like ``--on-at`` and ``frames.csv``.

The bag is read twice, streaming: first the small topics (crank speed,
estimates, commands), then the force, frame by frame (and a third time, force
and displacement together, for the frequency response); memory does not grow
with the bag beyond a few numbers per block. Outputs are written under a
temporary name and renamed when all are complete.

Exit codes: 0, or 2 with one line on stderr for a bad bag (not found, not a
bag, sqlite3, damaged MCAP, missing topics, unknown types) or argument.

Modules
-------
model
    Settings (:class:`ReportSettings`), results (:class:`BagReport`), topics
    and constants.
passes
    The two streaming passes over the bag: small topics, then the force.
bands
    1/3-octave band edges, band RMS from a Welch PSD, the table and goal.
frf
    Pass 3: the measured frequency response, displacement to force.
analysis
    :func:`analyse_bag`: the passes, then the numbers step by step.
plots, summary, output
    The figures, ``summary.md`` / ``frames.csv``, and :func:`write_report`.
cli
    ``main``, the ``acm-report`` entry point.
"""

from __future__ import annotations

from acm_tools.report.analysis import analyse_bag
from acm_tools.report.bands import band_rms, third_octave_edges_hz
from acm_tools.report.cli import main
from acm_tools.report.model import (
    BAND_FLOOR_N,
    BAND_RISE_LIMIT_DB,
    CAS_TOPIC,
    COMMAND_TOPIC,
    FORCE_TOPIC,
    HARMONIC_TOPIC,
    OUTPUT_FILES,
    THIRD_OCTAVE_CENTRES_HZ,
    BagReport,
    ReportSettings,
)
from acm_tools.report.output import write_report

__all__ = [
    'BAND_FLOOR_N',
    'BAND_RISE_LIMIT_DB',
    'CAS_TOPIC',
    'COMMAND_TOPIC',
    'FORCE_TOPIC',
    'HARMONIC_TOPIC',
    'OUTPUT_FILES',
    'THIRD_OCTAVE_CENTRES_HZ',
    'BagReport',
    'ReportSettings',
    'analyse_bag',
    'band_rms',
    'main',
    'third_octave_edges_hz',
    'write_report',
]
