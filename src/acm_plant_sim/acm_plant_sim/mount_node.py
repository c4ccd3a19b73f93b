"""``mount_sim``: the simulated ACM (mount, actuator, coil amplifier, lab sensors) as a ROS node.

Subscribes ``/lab/engine_displacement`` (the exciter input) and
``/acm/coil_command``; publishes ``/lab/transmitted_force`` (the load cell),
``/lab/engine_force`` and ``/lab/runner_displacement`` (truth for evaluation),
``/acm/coil_sense`` (what the amplifier measures itself) and ``/diagnostics``.
One output block per displacement block. In sim time it takes part in the
block protocol of :mod:`acm_graph.sim_sync` (the command it applies to a block
is the one the controller computed after the previous block).

``unit_seed`` >= 0 makes the simulated hardware unit number ``unit_seed`` of the
population of :mod:`acm_plant_sim.core.hardware` at ``ambient_temperature_c``, with the
effects of ``hardware_effects`` on (the rest ideal); the mount and actuator files are
then the nominal values the unit is drawn around (``docs/hardware.md``). The default,
-1, is the ideal model.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

from rclpy.node import Node

from acm_graph import diagnostics, qos
from acm_graph.msg_arrays import MAX_ARRAY, f64, oversized
from acm_graph.node_main import run_node
from acm_graph.ros_settings import check_overrides, declare_settings, read_settings
from acm_graph.sim_sync import BlockGate, BlockSync, ParticipantSettings, is_read
from acm_model.errors import ModelError
from acm_model.params import load_actuator_params, load_mount_params
from acm_model.settings import setting
from acm_msgs.msg import CoilCommand, CoilSense, SampledSignal
from acm_plant_sim.core import kernels
from acm_plant_sim.core.hardware import EFFECTS, HardwareUnit, draw_unit
from acm_plant_sim.core.mount_plant import MountPlant, MountSettings

__all__ = ['main']


@dataclass(frozen=True)
class NodeSettings:
    """ROS-side settings of mount_sim (beside :class:`MountSettings`)."""

    mount_params_file: str = setting(
        '', unit='', description='mount parameter YAML (Table 2 layout); empty: Table 2'
    )
    actuator_params_file: str = setting(
        '', unit='', description='actuator parameter YAML (Table 3 layout); empty: Table 3'
    )
    command_publishers: tuple[str, ...] = setting(
        ('controller', 'fxlms_controller'),
        unit='',
        description='the only nodes whose /acm/coil_command the amplifier obeys: while any '
        'other node publishes the topic, every command is refused and the coils go to zero '
        "(ERROR in /diagnostics); ['*']: any node. On a vehicle, SROS2 enclaves keep "
        'others off the domain (docs/setup.md)',
    )
    unit_seed: int = setting(
        -1,
        unit='',
        low=-1,
        high=1e9,
        description='the simulated hardware: -1 the ideal model (the datasheet unit); N >= 0 '
        'unit N of the population of acm_plant_sim.core.hardware, drawn from its tolerances '
        '(docs/hardware.md), the parameter files its nominal values',
    )
    ambient_temperature_c: float = setting(
        23.0,
        unit='degC',
        low=-40.0,
        high=125.0,
        description="the drawn unit's ambient temperature (its rubber, fluid and copper); "
        'not used with unit_seed -1',
    )
    hardware_effects: tuple[str, ...] = setting(
        tuple(EFFECTS),
        unit='',
        description="the drawn unit's effects left on, the others ideal (names of "
        'acm_plant_sim.core.hardware.EFFECTS); not used with unit_seed -1',
    )

    def hardware_unit(self) -> HardwareUnit | None:
        """The unit these settings name (None: the ideal model)."""
        if self.unit_seed < 0:
            return None
        unit = draw_unit(self.unit_seed, ambient_c=self.ambient_temperature_c)
        return unit.only(self.hardware_effects)


#: How often the amplifier looks at who publishes /acm/coil_command [s] (wall clock).
PUBLISHER_CHECK_S = 0.5


def _stamp(msg, t_ns: int) -> None:
    msg.header.stamp.sec = int(t_ns // 1_000_000_000)
    msg.header.stamp.nanosec = int(t_ns % 1_000_000_000)


def _unit_text(unit: HardwareUnit | None) -> str:
    """The simulated hardware in a few words, for the log."""
    if unit is None:
        return 'ideal (datasheet unit)'
    off = [name for name in EFFECTS if unit.only({name}) == unit.only(())]
    text = f'unit {unit.label} at {unit.ambient_c:g} degC'
    return text + (f' ({", ".join(off)} ideal)' if off else '')


def _warm_up(plant: MountPlant) -> None:
    """Load the plant's compiled kernels now, on a throwaway copy, not in the first block.

    Under numba's JIT (no current ahead-of-time build, see
    :mod:`acm_plant_sim.core.kernels`) the first call of a kernel in a process
    loads it from numba's cache (1-2 s here): in the first block that stalls
    the whole graph, close to the 2 s block timeout on a loaded machine. The
    copy integrates one output period at rest; ``plant`` itself is untouched.
    """
    import copy

    import numpy as np

    s = plant.settings
    span = plant.dt_ns * max(1, round(s.integration_rate_hz / s.output_rate_hz))
    copy.deepcopy(plant).advance(0, span, x_start_ns=0, x_rate_hz=1e9 / span, x_m=np.zeros(2))


class MountSimNode(Node):
    """Thin ROS shell around :class:`MountPlant`."""

    OUTPUTS = ('transmitted_force', 'engine_force', 'runner_displacement', 'coil_sense')

    def __init__(self) -> None:
        super().__init__('mount_sim')
        declare_settings(self, MountSettings)
        declare_settings(self, NodeSettings)
        declare_settings(self, ParticipantSettings)
        self.cfg = read_settings(self, MountSettings)
        self.ncfg = read_settings(self, NodeSettings)
        self.pcfg = read_settings(self, ParticipantSettings)
        check_overrides(self)
        mount = load_mount_params(self.ncfg.mount_params_file or None)
        actuator = load_actuator_params(self.ncfg.actuator_params_file or None)
        unit = self.ncfg.hardware_unit()
        self.plant = MountPlant(
            self.cfg, mount, actuator, **({} if unit is None else {'unit': unit})
        )
        _warm_up(self.plant)
        #: The simulated hardware in a few words (log, /diagnostics, and so acm-report).
        self.hardware = _unit_text(unit)
        t = qos.TOPICS
        self.pubs = {
            'transmitted_force': self.create_publisher(
                SampledSignal, t['transmitted_force'], qos.DATA
            ),
            'engine_force': self.create_publisher(SampledSignal, t['engine_force'], qos.DATA),
            'runner_displacement': self.create_publisher(
                SampledSignal, t['runner_displacement'], qos.DATA
            ),
            'coil_sense': self.create_publisher(CoilSense, t['coil_sense'], qos.DATA),
        }
        self.sync = BlockSync(
            self,
            outputs=[t[k] for k in self.OUTPUTS],
            inputs={t['engine_displacement']: 0, t['coil_command']: 1},
        )
        self.gate = BlockGate(self, self.sync, process=self._process, settings=self.pcfg)
        self.diag = diagnostics.DiagnosticsPublisher(self, hardware_id='acm_mount')
        self.gate.diagnostics = self.diag  # says there too what it waits for
        self._x_blocks: dict[int, SampledSignal] = {}
        self._next_start: int | None = None
        self.bad_displacement = 0
        self.sequence = 0
        self.failsafe_steps_total = 0
        # Fail-safe steps once the amplifier has followed commands through a whole block:
        # the commands came too late or stopped (the start, before the first, is not).
        self.starved_steps_total = 0
        self._following = False
        self.saturated_steps_total = 0
        self._failsafe_now = False
        self._foreign: tuple[str, ...] = ()  # publishers of coil commands not configured
        self._foreign_checked = -math.inf
        self.foreign_commands = 0
        self.create_subscription(SampledSignal, t['engine_displacement'], self._on_x, qos.DATA)
        self.create_subscription(CoilCommand, t['coil_command'], self._on_command, qos.DATA)
        self.sync.start_hello(ready=lambda: self.count_publishers(t['engine_displacement']) > 0)
        self.get_logger().info(
            f'mount_sim ready: {self.cfg.integration_rate_hz:g} Hz integration, '
            f'{self.cfg.supply_voltage_v:g} V supply, chassis {self.cfg.chassis}, '
            f'{"sim-time block protocol" if self.pcfg.sync_blocks else "wall time"}; '
            f'hardware {_unit_text(unit)}; {kernels.status()}'
        )

    # -- inputs ----------------------------------------------------------------
    def _on_x(self, msg: SampledSignal) -> None:
        self.sync.received(qos.TOPICS['engine_displacement'])
        n = len(msg.data)
        if oversized(msg, ('data',), 'samples'):
            self.bad_displacement += 1
            self.get_logger().warn(
                f'displacement block of {n} samples refused: more than {MAX_ARRAY["samples"]}',
                throttle_duration_sec=5.0,
            )
            return
        if n == 0 or not (msg.sample_rate_hz > 0.0) or msg.unit not in ('m', ''):
            self.bad_displacement += 1
            return
        start = int(msg.start_time_ns)
        end = start + round(n * 1e9 / msg.sample_rate_hz)
        if self._next_start is not None and start != self._next_start:
            self.bad_displacement += 1
            self.get_logger().warn(
                f'displacement block at {start} ns does not continue the simulation at '
                f'{self._next_start} ns; dropped',
                throttle_duration_sec=5.0,
            )
            return
        self._next_start = end
        self._x_blocks[start] = msg
        self.gate.submit(start, end)

    def foreign_publishers(self) -> tuple[str, ...]:
        """Nodes publishing /acm/coil_command that are not in ``command_publishers``."""
        allowed = self.ncfg.command_publishers
        if '*' in allowed:
            return ()
        now = time.monotonic()
        if now - self._foreign_checked > PUBLISHER_CHECK_S:
            self._foreign_checked = now
            infos = self.get_publishers_info_by_topic(qos.TOPICS['coil_command'])
            names = {allowed_name.strip('/') for allowed_name in allowed}
            self._foreign = tuple(
                sorted({i.node_name for i in infos} - names - {'_NODE_NAME_UNKNOWN_'})
            )
        return self._foreign

    def _on_command(self, msg: CoilCommand) -> None:
        self.sync.received(qos.TOPICS['coil_command'])
        foreign = self.foreign_publishers()
        if foreign:
            # Someone else commands the coils: nothing is obeyed, not even the controller
            # (which of the two sent a message DDS does not tell the subscriber).
            self.foreign_commands += 1
            self.plant.schedule.clear()
            self.get_logger().error(
                f'coil commands refused: /acm/coil_command is also published by '
                f'{", ".join(foreign)}, not a configured controller (command_publishers)',
                throttle_duration_sec=5.0,
            )
            self.gate.poll()
            return
        self.plant.schedule.offer(
            start_ns=msg.start_time_ns,
            rate_hz=msg.sample_rate_hz,
            current_1_a=msg.current_1_a,
            current_2_a=msg.current_2_a,
            voltage_ff_1_v=msg.voltage_ff_1_v,
            voltage_ff_2_v=msg.voltage_ff_2_v,
            enable=msg.enable,
            flux_1_wb=msg.flux_1_wb,
            flux_2_wb=msg.flux_2_wb,
        )
        self.gate.poll()

    # -- one block ---------------------------------------------------------------
    def _process(self, start_ns: int, end_ns: int) -> None:
        msg = self._x_blocks.pop(start_ns)
        try:
            out = self.plant.advance(
                start_ns,
                end_ns,
                x_start_ns=msg.start_time_ns,
                x_rate_hz=msg.sample_rate_hz,
                x_m=msg.data,
            )
        except ModelError as exc:
            self.bad_displacement += 1
            self.get_logger().error(f'block {start_ns} ns refused: {exc}')
            self.plant.time_ns = end_ns
            return
        self.sequence += 1
        self.failsafe_steps_total += out.failsafe_steps
        if self._following:
            self.starved_steps_total += out.failsafe_steps
        elif out.failsafe_steps == 0 and self.plant.schedule.accepted:
            self._following = True
        self.saturated_steps_total += out.voltage_saturated_steps
        self._failsafe_now = out.failsafe_steps > 0 and self.sequence > 1
        for key, data, quantity, unit, frame in (
            ('transmitted_force', out.transmitted_force_n, 'transmitted_force', 'N', 'load_cell'),
            ('engine_force', out.engine_force_n, 'engine_force', 'N', 'engine_side'),
            (
                'runner_displacement',
                out.runner_displacement_m,
                'runner_displacement',
                'm',
                'runner',
            ),
        ):
            if not is_read(self.pubs[key]):
                continue  # a lab instrument nobody reads
            m = SampledSignal(
                start_time_ns=out.start_ns,
                sample_rate_hz=out.rate_hz,
                sequence=self.sequence,
                quantity=quantity,
                unit=unit,
                data=f64(data),
            )
            _stamp(m, end_ns)
            m.header.frame_id = frame
            self.pubs[key].publish(m)
            self.sync.published(qos.TOPICS[key])
        cs = CoilSense(
            start_time_ns=out.start_ns,
            sample_rate_hz=out.rate_hz,
            sequence=self.sequence,
            state=CoilSense.STATE_FAILSAFE if out.failsafe_steps else CoilSense.STATE_ACTIVE,
            supply_voltage_v=self.cfg.supply_voltage_v,
            carrier_frequency_hz=self.cfg.carrier_frequency_hz,
            voltage_1_v=f64(out.voltage_1_v),
            voltage_2_v=f64(out.voltage_2_v),
            current_1_a=f64(out.current_1_a),
            current_2_a=f64(out.current_2_a),
        )
        _stamp(cs, end_ns)
        cs.header.frame_id = 'acm_amplifier'
        self.pubs['coil_sense'].publish(cs)
        self.sync.published(qos.TOPICS['coil_sense'])
        if self.sequence % self.pcfg.diagnostics_period_blocks == 0 or out.failsafe_steps:
            self._publish_diagnostics(end_ns, out)

    def _publish_diagnostics(self, t_ns: int, out) -> None:
        s = self.plant.schedule
        level = diagnostics.OK
        msg = 'following commands'
        if out.failsafe_steps:
            level = diagnostics.WARN
            msg = 'fail-safe: no valid coil command, currents ramped to zero'
        if self._foreign:
            level = diagnostics.ERROR
            msg = (
                'fail-safe: coil commands refused, /acm/coil_command is also published by '
                f'{", ".join(self._foreign)} (not in command_publishers)'
            )
        if s.rejected or self.gate.deadline_misses or self.bad_displacement:
            level = diagnostics.WARN if level == diagnostics.OK else level
        i1, i2 = self.plant.coil_currents_a
        self.diag.publish(
            level,
            msg,
            {
                'blocks': self.sequence,
                'commands_accepted': s.accepted,
                'commands_rejected': s.rejected,
                'commands_refused_foreign_publisher': self.foreign_commands,
                'last_reject_reason': s.last_reject_reason,
                'clamped_current_samples': s.clamped_samples,
                'failsafe_steps_total': self.failsafe_steps_total,
                'starved_ms_total': round(
                    self.starved_steps_total * 1e3 / self.cfg.integration_rate_hz, 3
                ),
                'voltage_saturated_steps_total': self.saturated_steps_total,
                'deadline_misses': self.gate.deadline_misses,
                'last_missing_inputs': ' '.join(self.gate.last_missing),
                'bad_displacement_blocks': self.bad_displacement,
                'coil_1_current_a': f'{i1:.4f}',
                'coil_2_current_a': f'{i2:.4f}',
                'hardware': self.hardware,
                **{
                    f'coil_{k}_copper_c': f'{c:.1f}'
                    for k, c in enumerate(self.plant.copper_temperature_c, 1)
                    if math.isfinite(c)
                },
            },
            stamp_ns=t_ns,
        )


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run acm_plant_sim mount_sim``."""
    return run_node('mount_sim', MountSimNode, args=args)


if __name__ == '__main__':
    sys.exit(main())
