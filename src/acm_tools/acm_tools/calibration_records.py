"""The records a gain map is built from: simulated in this process, or lab bags.

A calibration record is a steady operating point cut into the graph's 10 ms
blocks (:class:`Block`): the block's CAS and CAM edges, the engine load, and
either the load cell's chassis force (``/lab/transmitted_force``, for the
pre-built map) or coil 1's terminal voltage and current with the sensing
carrier on (``/acm/coil_sense``, for the in-situ map, which needs no lab
sensor). Three sources give the same blocks:

* :func:`simulated_blocks` runs engine_sim's and mount_sim's cores in this
  process (fast; the numbers the nodes would publish);
* :func:`bag_blocks` reads a bag recorded on a rig or in a car (rosbag2
  layout, MCAP storage) with those topics;
* :func:`record_lab_bags` records such bags with the simulator's node graph
  (engine_sim, mount_sim and ``record --sync`` as separate processes; for in
  situ also a disabled ``controller``, whose zero-current commands keep the
  amplifier out of its fail-safe so that the carrier runs), one bag per grid
  node, plus a coast-down bag from which the wheel's tooth-pitch errors are
  learned (:func:`tooth_table_from_bag`).

Bag layout expected by :func:`bag_blocks` (types of ``acm_msgs``):
``/engine/cas`` and ``/engine/cam`` (PulseTrain; the CAS windows define the
blocks), ``/vehicle/engine_state`` (EngineState: load, fuel cut), and
``/lab/transmitted_force`` (SampledSignal, N) or ``/acm/coil_sense``
(CoilSense, with ``carrier_frequency_hz`` > 0).
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from acm_estimator.core.errors import EstimatorError
from acm_estimator.core.estimator import Estimator
from acm_estimator.core.settings import EstimatorSettings
from acm_estimator.core.tooth_learning import ToothTable
from acm_model.params import MountParams, load_actuator_params, load_mount_params
from acm_plant_sim.core.engine import EngineSettings, EngineSimulator
from acm_plant_sim.core.mount_plant import MountPlant, MountSettings

__all__ = [
    'INSITU_TOPICS',
    'PREBUILT_TOPICS',
    'Block',
    'LabBag',
    'bag_blocks',
    'record_lab_bags',
    'simulated_blocks',
    'tooth_table_from_bag',
]

BLOCK_NS = 10_000_000
#: Topics a pre-built (load cell) calibration bag must hold.
PREBUILT_TOPICS = ('/engine/cas', '/engine/cam', '/vehicle/engine_state', '/lab/transmitted_force')
#: Topics an in-situ calibration bag must hold (no lab sensor).
INSITU_TOPICS = ('/engine/cas', '/engine/cam', '/vehicle/engine_state', '/acm/coil_sense')
#: The sensing carrier of the in-situ records [Hz], [A].
CARRIER_HZ = 2000.0
CARRIER_A = 0.02


@dataclass(frozen=True)
class Block:
    """What one 10 ms block of a record holds for calibration."""

    start_ns: int
    end_ns: int
    cas_ns: np.ndarray
    cam_ns: np.ndarray
    load: float
    rate_hz: float  # sample rate of force_n or coil_v/coil_i [Hz]
    force_n: np.ndarray  # load cell (pre-built), empty for in situ [N]
    coil_v: np.ndarray  # coil 1 voltage (in situ), empty otherwise [V]
    coil_i: np.ndarray  # coil 1 current (in situ) [A]
    carrier_hz: float  # sensing carrier [Hz], 0 without
    samples_start_ns: int | None = None  # time of the first sample; None: start_ns
    fuel_cut: bool = False

    @property
    def sample_start_ns(self) -> int:
        """Time of the first force or coil sample [ns]."""
        return self.start_ns if self.samples_start_ns is None else self.samples_start_ns


def simulated_blocks(
    *,
    rpm: float,
    load: float,
    duration_s: float,
    seed: int,
    carrier_hz: float = 0.0,
    carrier_a: float = CARRIER_A,
    engine: EngineSettings | None = None,
    mount: MountParams | None = None,
) -> Iterator[Block]:
    """A steady operating point run on the simulator cores, block by block.

    Parameters
    ----------
    rpm : float
        Mean engine speed [rev/min]. load : float, engine load [1].
    duration_s : float
        Length of the record [s]. seed : int, the engine's random streams.
    carrier_hz : float
        Sensing carrier [Hz]; > 0 gives an in-situ record (coil signals, no
        load cell), 0 a pre-built one (load cell force).
    """
    es = replace(
        engine or EngineSettings(),
        scenario='steady',
        steady_speed_rpm=float(rpm),
        steady_load=float(load),
        seed=int(seed),
    )
    sim = EngineSimulator(es)
    ms = MountSettings(carrier_frequency_hz=carrier_hz, carrier_amplitude_a=carrier_a)
    plant = MountPlant(ms, mount or load_mount_params(), load_actuator_params())
    n_cmd = round(ms.command_rate_hz * 0.03)
    for _ in range(round(duration_s * 1e9 / BLOCK_NS)):
        b = sim.advance(sim.time_ns + BLOCK_NS)
        if carrier_hz > 0:  # a disabled controller keeps commanding zero current
            plant.schedule.offer(
                start_ns=b.t_start_ns,
                rate_hz=ms.command_rate_hz,
                current_1_a=np.zeros(n_cmd),
                current_2_a=np.zeros(n_cmd),
                voltage_ff_1_v=[],
                voltage_ff_2_v=[],
                enable=False,
            )
        out = plant.advance(
            b.t_start_ns,
            b.t_end_ns,
            x_start_ns=b.displacement_start_ns,
            x_rate_hz=b.displacement_rate_hz,
            x_m=b.displacement_m,
        )
        insitu = carrier_hz > 0
        yield Block(
            b.t_start_ns,
            b.t_end_ns,
            b.cas_edge_ns,
            b.cam_edge_ns,
            float(b.load),
            out.rate_hz,
            np.zeros(0) if insitu else out.transmitted_force_n,
            out.voltage_1_v if insitu else np.zeros(0),
            out.current_1_a if insitu else np.zeros(0),
            carrier_hz,
            fuel_cut=bool(b.fuel_cut),
        )


# -- bags -----------------------------------------------------------------------------------
def bag_blocks(
    path: Path | str, *, insitu: bool | None = None, require_signal: bool = True
) -> Iterator[Block]:
    """The calibration blocks of a bag, streamed.

    Parameters
    ----------
    path : path
        A rosbag2 bag folder (MCAP storage) with the topics of the module
        docstring.
    insitu : bool, optional
        True: use ``/acm/coil_sense``; False: ``/lab/transmitted_force``;
        None: whichever the bag holds (the load cell first).
    require_signal : bool
        False: only pulses and engine state are needed (a coast-down for the
        tooth table); the blocks then carry no force or coil samples.

    Raises
    ------
    acm_bag.errors.BagError
        Not a bag, or a needed topic is missing (one line naming both).
    EstimatorError
        The coil signals carry no carrier, or samples do not fit their block.
    """
    from acm_bag.errors import MissingTopicError
    from acm_bag.replay import BagSource, iter_blocks

    with BagSource(path) as src:
        need = ['/engine/cas', '/engine/cam', '/vehicle/engine_state']
        src.require(need, why='a calibration record needs the pulses and the engine load')
        signal = None
        if require_signal:
            if insitu is None:
                insitu = '/lab/transmitted_force' not in src.topics
            signal = '/acm/coil_sense' if insitu else '/lab/transmitted_force'
            if signal not in src.topics:
                what = (
                    'the coil signals of an in-situ record'
                    if insitu
                    else 'the load cell of a pre-built record'
                )
                raise MissingTopicError(f'{src.path}: no {signal} in the bag ({what})')
        topics = [*need, *([signal] if signal else [])]
        load, fuel_cut = math.nan, False
        for blk in iter_blocks(src, topics):
            cas, cam = np.zeros(0, np.int64), np.zeros(0, np.int64)
            force = volt = cur = np.zeros(0)
            rate, carrier, s0 = 0.0, 0.0, None
            for m in blk.messages:
                msg = src.decode(m)
                if m.topic == '/engine/cas':
                    cas = np.asarray(msg.edge_time_ns, dtype=np.int64)
                elif m.topic == '/engine/cam':
                    cam = np.asarray(msg.edge_time_ns, dtype=np.int64)
                elif m.topic == '/vehicle/engine_state':
                    load, fuel_cut = float(msg.load), bool(msg.fuel_cut)
                elif m.topic == '/lab/transmitted_force':
                    force = np.asarray(msg.data, dtype=float)
                    rate, s0 = float(msg.sample_rate_hz), int(msg.start_time_ns)
                elif m.topic == '/acm/coil_sense':
                    volt = np.asarray(msg.voltage_1_v, dtype=float)
                    cur = np.asarray(msg.current_1_a, dtype=float)
                    rate, s0 = float(msg.sample_rate_hz), int(msg.start_time_ns)
                    carrier = float(msg.carrier_frequency_hz)
                    if carrier <= 0 and msg.state == 0:
                        raise EstimatorError(
                            f'{src.path}: /acm/coil_sense at {blk.end_ns * 1e-9:.3f} s has no '
                            f'sensing carrier (carrier_frequency_hz = {carrier}); an in-situ '
                            f'record needs mount_sim with carrier_frequency_hz > 0'
                        )
            if len(force) + len(volt) and rate <= 0:
                raise EstimatorError(
                    f'{src.path}: samples at {blk.end_ns * 1e-9:.3f} s have sample rate {rate} Hz'
                )
            if carrier <= 0:
                volt = cur = np.zeros(0)
            yield Block(
                blk.start_ns,
                blk.end_ns,
                cas,
                cam,
                load,
                rate,
                force,
                volt,
                cur,
                carrier,
                samples_start_ns=s0,
                fuel_cut=fuel_cut,
            )


def tooth_table_from_bag(
    path: Path | str, *, settings: EstimatorSettings | None = None
) -> ToothTable:
    """The wheel's tooth-pitch errors, learned from a coast-down bag (fuel cut).

    Raises
    ------
    EstimatorError
        The bag holds no fuel cut long enough to learn from.
    """
    est = Estimator(settings or EstimatorSettings())
    for b in bag_blocks(path, require_signal=False):
        est.process_block(
            b.cas_ns, b.cam_ns, b.start_ns, b.end_ns, load=b.load, fuel_cut=b.fuel_cut
        )
    try:
        table = est.learner.table()
    except EstimatorError as exc:
        raise EstimatorError(f'{path}: {exc}') from None
    if table is None:
        raise EstimatorError(
            f'{path}: no tooth table learned (the bag needs a fuel cut, '
            f'/vehicle/engine_state fuel_cut true, over a speed range)'
        )
    return table


# -- recording lab bags with the simulator --------------------------------------------------
@dataclass(frozen=True)
class LabBag:
    """One recorded calibration bag and the grid node it was recorded at."""

    path: Path
    rpm: float
    load: float


def point_name(rpm: float, load: float) -> str:
    """Folder name of the bag of one grid node, e.g. ``rpm0750_load0.20``."""
    return f'rpm{rpm:04.0f}_load{load:.2f}'


def _run_graph(
    bag: Path,
    log_dir: Path,
    *,
    engine_args: Sequence[str],
    topics: Sequence[str],
    duration_s: float,
    plant: str,
) -> None:
    """One recording: engine_sim + ``record --sync``, with ``plant`` 'none', 'passive'
    (mount_sim) or 'insitu' (mount_sim with the carrier and a disabled controller)."""
    from acm_tools.graph_runner import record_graph

    nodes = {
        'none': [],
        'passive': [('acm_plant_sim', 'mount_sim')],
        'insitu': [
            (
                'acm_plant_sim',
                'mount_sim',
                '-p',
                f'carrier_frequency_hz:={CARRIER_HZ}',
                '-p',
                f'carrier_amplitude_a:={CARRIER_A}',
            ),
            ('acm_controller', 'controller', '-p', 'enable:=false'),
        ],
    }[plant]
    record_graph(
        bag,
        log_dir,
        topics=list(topics),
        nodes=nodes,
        engine_args=list(engine_args),
        duration_s=duration_s,
    )


def record_lab_bags(
    out: Path,
    *,
    rpm_grid: Sequence[float],
    load_grid: Sequence[float],
    insitu: bool,
    seed: int,
    duration_s: float,
    coast_down: bool = True,
    engine_params: Path | None = None,
    engine: EngineSettings | None = None,
    log=print,
) -> list[LabBag]:
    """Record one calibration bag per grid node with the simulator's node graph.

    Parameters
    ----------
    out : Path
        Folder for the bags: ``coast_down/`` (the tooth-table record) and one
        ``rpmNNNN_loadL.LL/`` per node.
    rpm_grid, load_grid : sequence of float
        Speeds [rev/min] (600 to 3000, engine_sim's steady range) and loads [1].
    insitu : bool
        Record the coil signals with the sensing carrier instead of the load cell.
    seed : int
        The simulated car (its tooth errors, cylinders, combustion).
    duration_s : float
        Sim time per node [s] (settling plus measuring).
    engine_params : Path, optional
        An engine_sim parameter file for the car's engine (``--params-file``; the
        grid node's scenario, seed, speed and load override it), and ``engine``,
        the settings it holds (its coast-down length).
    """
    out = Path(out)
    base_args = ['--params-file', str(engine_params)] if engine_params else []
    out.mkdir(parents=True, exist_ok=True)
    logs = out / 'logs'
    topics = INSITU_TOPICS if insitu else PREBUILT_TOPICS
    if coast_down:
        es = engine or EngineSettings()
        _run_graph(
            out / 'coast_down',
            logs / 'coast_down',
            topics=PREBUILT_TOPICS[:3],
            engine_args=[*base_args, '-p', 'scenario:=coast_down', '-p', f'seed:={seed}'],
            duration_s=es.coast_down_duration_s,
            plant='none',
        )
        log(f'  recorded {out / "coast_down"}')
    bags = []
    for rpm in rpm_grid:
        for load in load_grid:
            bag = out / point_name(rpm, load)
            _run_graph(
                bag,
                logs / bag.name,
                topics=topics,
                duration_s=duration_s,
                plant='insitu' if insitu else 'passive',
                engine_args=[
                    *base_args,
                    '-p',
                    'scenario:=steady',
                    '-p',
                    f'seed:={seed}',
                    '-p',
                    f'steady_speed_rpm:={float(rpm)}',
                    '-p',
                    f'steady_load:={float(load)}',
                ],
            )
            bags.append(LabBag(bag, float(rpm), float(load)))
            log(f'  recorded {bag}')
    shutil.rmtree(logs, ignore_errors=True)
    return bags
