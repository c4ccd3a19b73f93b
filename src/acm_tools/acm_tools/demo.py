"""``acm-demo``: the main job. The closed-loop idle test of the paper's Section 6, in simulation.

Every node runs as its own process on the sim-time block protocol:
engine_sim (750 rev/min idle in D) shakes mount_sim; the estimator sees only
the crank and cam pulses; the controller is off for the first half and
switched on at ``--on-at`` seconds; ``record`` writes everything to a bag
(rosbag2 layout, MCAP storage). Then ``acm-report`` reads the bag back and
prints the firing-order and RMS reduction of the chassis force and writes
its figures. ``--baseline`` runs the same graph once more with the ACM never on and
gives the report that bag as its baseline (``acm-report --baseline``): the orders and
bands of the same window of both runs.

``--unit SEED`` runs a drawn unit of the hardware population instead of the datasheet unit,
as production would: calibrated first on the end-of-line rig (:mod:`acm_tools.eol`, at
23 degC, its record written beside the bag and given to the controller as its
``calibration_file``), with the ambient as the ECU's temperature input (``--no-eol``: the
controller on the datasheet alone). ``--supply`` sets the amplifier's supply once, for
mount_sim, the controller and the rig.

``--scenario two_mounts`` runs one engine with two ACMs (a front mount under ``/front``,
a rear one under ``/rear``, each with its own mount_sim, estimator and controller) from the
launch file ``acm_bringup/launch/two_mounts.launch.xml`` through ``acm-launch``, into one bag
(``OUT/two_mounts``), and reports each mount (``OUT/report_front``, ``OUT/report_rear``).

``--scenario exciter`` runs the paper's dynamic-stiffness test (Fig. 17) from
``exciter.launch.xml``: ``exciter_sim`` moves the engine side of the mount in a stepped sine
(``exciter_sim.yaml``: 0.1 mm, 20 to 100 Hz) twice, the ACM off in the first sweep and on in
the second, with the rig's reference in place of the estimator; the report
(``OUT/report``) gives the dynamic stiffness off and on at each frequency.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

from acm_tools.graph_runner import GraphRunner, executable_path

__all__ = ['SCENARIOS', 'main']

#: What ``--scenario`` runs.
SCENARIOS = ('idle', 'two_mounts', 'exciter')

#: Options of the idle scenario that the two-mount launch file does not take.
_IDLE_ONLY = {
    'unit': ('--unit', -1),
    'temperature': ('--temperature', 23.0),
    'no_eol': ('--no-eol', False),
    'no_runner_sensing': ('--no-runner-sensing', False),
    'baseline': ('--baseline', False),
    'bag_clock': ('--bag-clock', 'sim'),
}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-demo`` console script."""
    p = argparse.ArgumentParser(prog='acm-demo', description=__doc__.splitlines()[0])
    p.add_argument('--out', default='out/demo', help='output folder (default: out/demo)')
    p.add_argument(
        '--scenario',
        default='idle',
        choices=SCENARIOS,
        help='idle: one ACM at idle in D (default); two_mounts: one engine, a front and a rear '
        'ACM, each in its namespace (two_mounts.launch.xml); exciter: the dynamic-stiffness '
        "test of the paper's Fig. 17, a stepped sine of the engine-side motion with the ACM off "
        'and then on (exciter.launch.xml)',
    )
    p.add_argument(
        '--duration',
        type=float,
        default=None,
        help='sim time to run [s] (default 6; the exciter runs its program)',
    )
    p.add_argument(
        '--on-at',
        type=float,
        default=None,
        help='sim time the ACM is enabled [s] (default 3; the exciter: its second sweep)',
    )
    p.add_argument(
        '--mode',
        default='flux',
        choices=('flux', 'shaped', 'naive', 'bias'),
        help='drive of the controller: flux (default) or a current drive',
    )
    p.add_argument(
        '--bag-clock',
        default='sim',
        choices=('sim', 'wall'),
        help='log times of the bag: sim (record --sync, the default: the graph waits for '
        'the recorder) or wall (receive time of a recorder that only listens, and the time '
        'source waiting for each block before the next: for acm-bench latency)',
    )
    p.add_argument(
        '--unit',
        type=int,
        default=-1,
        metavar='SEED',
        help='simulate unit SEED of the hardware population (its coil, amplifier, sensor and '
        'rubber tolerances, docs/hardware.md) instead of the ideal datasheet unit (-1)',
    )
    p.add_argument(
        '--temperature',
        type=float,
        default=23.0,
        metavar='C',
        help="the drawn unit's ambient temperature [degC] (default 23; with --unit)",
    )
    p.add_argument(
        '--no-eol',
        action='store_true',
        help="with --unit: the controller without the unit's end-of-line record and "
        'temperature input (the datasheet alone)',
    )
    p.add_argument(
        '--supply',
        type=float,
        default=13.5,
        metavar='V',
        help="the coil amplifier's supply [V], for mount_sim, the controller and the "
        'end-of-line rig (default 13.5)',
    )
    p.add_argument(
        '--no-runner-sensing',
        action='store_true',
        help="the controller's runner sensing off (it still plans with the coils' sensed "
        'resistance)',
    )
    p.add_argument(
        '--baseline',
        action='store_true',
        help='run the graph a second time with the ACM never on (same engine, same seed) and '
        'give the report that bag as its baseline: the fair band and order table '
        '(report/baseline.md)',
    )
    args = p.parse_args(argv)
    if not -1 <= args.unit <= 1_000_000:
        print(
            f'acm-demo: --unit {args.unit}: expected -1 (ideal) or a seed 0..1000000',
            file=sys.stderr,
        )
        return 2
    if not -40.0 <= args.temperature <= 125.0:
        print(
            f'acm-demo: --temperature {args.temperature:g}: expected -40 to 125 degC',
            file=sys.stderr,
        )
        return 2
    if not 6.0 <= args.supply <= 60.0:
        print(f'acm-demo: --supply {args.supply:g}: expected 6 to 60 V', file=sys.stderr)
        return 2
    if args.scenario == 'exciter':
        given = [
            f for f, v in (('--duration', args.duration), ('--on-at', args.on_at)) if v is not None
        ]
        given += [f for key, (f, default) in _IDLE_ONLY.items() if getattr(args, key) != default]
        if given:
            print(
                f'acm-demo: {given[0]} does not go with --scenario exciter (it runs its '
                'program, exciter_sim.yaml, the ACM on for the second sweep)',
                file=sys.stderr,
            )
            return 2
        return _exciter(args, Path(args.out))
    args.duration = 6.0 if args.duration is None else args.duration
    args.on_at = 3.0 if args.on_at is None else args.on_at
    if not 0.5 < args.on_at < args.duration - 0.5:
        print(
            f'acm-demo: --on-at {args.on_at:g} must leave 0.5 s before and after it '
            f'within --duration {args.duration:g}',
            file=sys.stderr,
        )
        return 2
    out = Path(args.out)
    if args.scenario == 'two_mounts':
        given = [
            flag for key, (flag, default) in _IDLE_ONLY.items() if getattr(args, key) != default
        ]
        if given:
            print(
                f'acm-demo: {given[0]} goes with --scenario idle only (two_mounts runs the '
                'datasheet unit on both mounts, from its launch file)',
                file=sys.stderr,
            )
            return 2
        return _two_mounts(args, out)
    bag = out / 'idle_closed_loop'
    out.mkdir(parents=True, exist_ok=True)
    hardware = (
        'the ideal datasheet unit'
        if args.unit < 0
        else f'hardware unit {args.unit} at {args.temperature:g} degC'
    )
    sensing = '' if not args.no_runner_sensing else ', runner sensing off'
    print(
        f'acm-demo: idle in D, ACM off until {args.on_at:g} s then on ({args.mode}{sensing}), '
        f'{args.duration:g} s of sim time, {hardware}, {args.supply:g} V; logs in '
        f'{out / "logs"}'
    )
    args.calibration = None
    if args.unit >= 0 and not args.no_eol:
        args.calibration = out / f'eol_unit{args.unit}.yaml'
        _calibrate(args, args.calibration)
    rc = _run_graph(args, bag, out / 'logs', acm=True)
    if rc:
        return rc
    base = out / 'idle_acm_off'
    if args.baseline:
        print(
            f"acm-demo: the same run with the ACM never on, for the report's baseline; "
            f'logs in {out / "logs_acm_off"}'
        )
        rc = _run_graph(args, base, out / 'logs_acm_off', acm=False)
        if rc:
            return rc
    baseline = ('--baseline', str(base)) if args.baseline else ()
    return _report(bag, out / 'report', args.on_at, *baseline)


def _tool(name: str, *argv: str) -> int:
    """Run the acm_tools console script ``name`` with ``argv``; its exit code."""
    exe = executable_path('acm_tools', name)
    return subprocess.run([sys.executable, str(exe), *argv], check=False).returncode


def _report(bag: Path, out: Path, on_at_s: float, *more: str) -> int:
    """``acm-report BAG --out OUT --on-at ON_AT_S [MORE]``; its exit code."""
    return _tool('acm-report', str(bag), '--out', str(out), '--on-at', f'{on_at_s}', *more)


def _launch(file: str, out: Path, what: str, *given: str) -> int:
    """``acm-launch acm_bringup FILE GIVEN`` with its logs in ``OUT/logs``; 0, or 1 said."""
    if _tool('acm-launch', 'acm_bringup', file, *given, '--logs', str(out / 'logs')):
        print(f'acm-demo: the {what} launch failed; see {out / "logs"}', file=sys.stderr)
        return 1
    return 0


def _fresh_bag(out: Path, name: str) -> Path:
    """``OUT/NAME``, removed if it exists (``OUT`` made)."""
    bag = out / name
    if bag.exists():
        shutil.rmtree(bag)
    out.mkdir(parents=True, exist_ok=True)
    return bag


def _two_mounts(args: argparse.Namespace, out: Path) -> int:
    """The two-mount car from its launch file, then a report of each mount."""
    bag = _fresh_bag(out, 'two_mounts')
    print(
        f'acm-demo: one engine at idle in D, a front and a rear ACM ({args.mode}), off until '
        f'{args.on_at:g} s then on, {args.duration:g} s of sim time, {args.supply:g} V; logs '
        f'in {out / "logs"}',
        flush=True,
    )
    given = (
        f'bag:={bag}',
        f'duration_s:={args.duration}',
        f'enable_at_s:={args.on_at}',
        f'mode:={args.mode}',
        f'supply_voltage_v:={args.supply}',
    )
    if _launch('two_mounts.launch.xml', out, 'two-mount', *given):
        return 1
    for ns in ('/front', '/rear'):
        print(f'acm-demo: the {ns[1:]} mount ({ns})', flush=True)
        rc = _report(bag, out / f'report_{ns[1:]}', args.on_at, '--namespace', ns)
        if rc != 0:
            return rc
    return 0


def _exciter(args: argparse.Namespace, out: Path) -> int:
    """The exciter test from its launch file, the ACM on for the second sweep; its report."""
    from acm_plant_sim.core.exciter import ExciterProgram, ExciterSettings

    program = ExciterProgram(ExciterSettings())  # (exciter_sim.yaml's defaults)
    bag = _fresh_bag(out, 'exciter')
    freqs = ', '.join(f'{f:g}' for f in program.settings.frequencies_hz)
    print(
        f'acm-demo: exciter, {program.settings.amplitude_m * 1e3:g} mm at [{freqs}] Hz, '
        f'{program.settings.dwell_s:g} s each, the ACM ({args.mode}) off in the first sweep and '
        f'on from {program.sweep_s:g} s, {program.length_s:g} s of sim time, {args.supply:g} V; '
        f'logs in {out / "logs"}',
        flush=True,
    )
    given = (
        f'bag:={bag}',
        f'enable_at_s:={program.sweep_s}',
        f'mode:={args.mode}',
        f'supply_voltage_v:={args.supply}',
    )
    if _launch('exciter.launch.xml', out, 'exciter', *given):
        return 1
    return _report(bag, out / 'report', program.sweep_s)


def _calibrate(args: argparse.Namespace, path: Path) -> None:
    """The drawn unit on the end-of-line rig at 23 degC (``acm-eol``): its record to ``path``."""
    from acm_controller.core.calibration import save_record
    from acm_controller.core.controller_settings import ControllerSettings
    from acm_plant_sim.core.hardware import draw_unit
    from acm_tools.eol import calibrate_unit

    t0 = time.monotonic()
    print(f'acm-demo: unit {args.unit} on the end-of-line rig (23 degC) ...', flush=True)
    settings = ControllerSettings(mode=args.mode, supply_voltage_v=args.supply)
    rec = calibrate_unit(
        draw_unit(args.unit, ambient_c=23.0), rig_temperature_c=23.0, controller=settings
    )
    save_record(rec, path)
    print(f'acm-demo: its record in {path} ({time.monotonic() - t0:.0f} s)')


def _controller_args(args: argparse.Namespace) -> list[str]:
    """The controller's parameters for the run: drive, supply, sensing, production inputs."""
    out = ['-p', f'mode:={args.mode}', '-p', f'supply_voltage_v:={args.supply}']
    if args.no_runner_sensing:
        out += ['-p', 'runner_sensing:=false']
    if args.calibration is not None:
        out += [
            '-p',
            f'calibration_file:={args.calibration.resolve()}',
            '-p',
            f'mount_temperature_c:={args.temperature}',
            '-p',
            "mount_temperature_source:='ECU ambient'",
        ]
    return out


def _run_graph(args: argparse.Namespace, bag: Path, logs: Path, *, acm: bool) -> int:
    """Run the graph once into ``bag`` (the controller switched on at ``--on-at`` with
    ``acm``, never without it); 0, or the exit code of a failure (said on stderr)."""
    if bag.exists():
        shutil.rmtree(bag)
    runner = GraphRunner(logs)
    t0 = time.monotonic()
    switch = ('-p', f'enable_at_s:={args.on_at}') if acm else ('-p', 'enable:=false')
    try:
        if args.bag_clock == 'sim':
            runner.start('acm_bag', 'record', args=[str(bag), '--all', '--sync'])
        else:
            runner.start('acm_bag', 'record', args=[str(bag), '--all'], participant=False)
        runner.start(
            'acm_plant_sim',
            'mount_sim',
            '-p',
            f'unit_seed:={args.unit}',
            '-p',
            f'ambient_temperature_c:={args.temperature}',
            '-p',
            f'supply_voltage_v:={args.supply}',
        )
        runner.start('acm_estimator', 'estimator')
        runner.start('acm_controller', 'controller', *switch, *_controller_args(args))
        # For acm-bench latency the time source waits for each block before the next:
        # a block ahead, the next CAS block goes out before this block's command.
        lead = ('-p', 'lead_blocks:=0') if args.bag_clock == 'wall' else ()
        engine = runner.start_time_source(
            '-p', 'scenario:=idle_d', '-p', 'settle_s:=1.0', *lead, duration_s=args.duration
        )
        rc = runner.wait(engine, timeout_s=args.duration * 60 + 120)
        time.sleep(0.5)
    except (FileNotFoundError, TimeoutError) as exc:
        runner.stop()
        print(f'acm-demo: {exc}', file=sys.stderr)
        return 1
    codes = runner.stop()
    wall = time.monotonic() - t0
    bad = {k: v for k, v in codes.items() if v not in (0, None)}
    if rc != 0 or bad:
        print(
            f'acm-demo: a node failed: {bad or {"engine_sim": rc}}; see {logs}',
            file=sys.stderr,
        )
        return 1
    print(f'acm-demo: graph finished in {wall:.1f} s wall; bag {bag}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
