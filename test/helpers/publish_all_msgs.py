"""Test helper process: publishes one filled message of every acm_msgs type, 20 times a second.

Topics are ``/smoke/<TypeName>``; the field values are fixed so the receiving
test can check that every field crossed DDS intact.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from acm_msgs.msg import (
    BlockDone,
    CoilCommand,
    CoilSense,
    EngineState,
    HarmonicEstimate,
    PulseTrain,
    SampledSignal,
)


def build() -> dict[str, object]:
    pt = PulseTrain(
        sensor=PulseTrain.SENSOR_CAS,
        teeth_per_rev=60,
        missing_teeth=2,
        timer_resolution_ns=1000,
        window_start_ns=10_000_000,
        window_end_ns=20_000_000,
        sequence=7,
        edge_time_ns=[10_000_001_000, 10_000_334_000, 19_999_999_000],
        edge_polarity=[1, 1, 1],
    )
    es = EngineState(
        load=0.25,
        throttle=0.1,
        gear=EngineState.GEAR_DRIVE,
        coolant_temperature_k=358.15,
        engine_speed_rpm=750.0,
        fuel_cut=False,
    )
    he = HarmonicEstimate(
        valid=True,
        status=HarmonicEstimate.STATUS_OK,
        crank_angle_rad=1.5,
        engine_speed_rad_s=78.54,
        engine_speed_rpm=750.0,
        load=0.25,
        window_s=0.16,
        order=[2.0, 4.0],
        frequency_hz=[25.0, 50.0],
        amplitude_n=[30.0, 3.0],
        phase_rad=[0.5, -1.0],
        speed_amplitude_rad_s=[2.0, 0.2],
        speed_phase_rad=[0.1, 0.2],
        quality=[0.99, 0.8],
    )
    cc = CoilCommand(
        start_time_ns=30_000_000,
        sample_rate_hz=20000.0,
        sequence=3,
        enable=True,
        mode=CoilCommand.MODE_SHAPED,
        current_1_a=[0.0, 1.0, 2.0],
        current_2_a=[0.5, 0.0, 0.0],
        voltage_ff_1_v=[],
        voltage_ff_2_v=[],
        force_amplitude_n=40.0,
        force_phase_rad=0.3,
        saturated=False,
    )
    cs = CoilSense(
        start_time_ns=40_000_000,
        sample_rate_hz=20000.0,
        sequence=4,
        state=CoilSense.STATE_ACTIVE,
        supply_voltage_v=13.5,
        carrier_frequency_hz=2000.0,
        voltage_1_v=[1.0, 2.0],
        voltage_2_v=[3.0, 4.0],
        current_1_a=[0.1, 0.2],
        current_2_a=[0.3, 0.4],
    )
    ss = SampledSignal(
        start_time_ns=50_000_000,
        sample_rate_hz=5000.0,
        sequence=5,
        quantity='engine_displacement',
        unit='m',
        data=[1e-4, -1e-4, 0.5e-4],
    )
    bd = BlockDone(
        node='/mount_sim',
        block_end_ns=60_000_000,
        sequence=6,
        topics=['/lab/transmitted_force', '/acm/coil_sense'],
        published=[6, 6],
    )
    return {
        'PulseTrain': pt,
        'EngineState': es,
        'HarmonicEstimate': he,
        'CoilCommand': cc,
        'CoilSense': cs,
        'SampledSignal': ss,
        'BlockDone': bd,
    }


def main(args: list[str] | None = None) -> int:
    rclpy.init(args=args)
    node = rclpy.create_node('smoke_publisher')
    msgs = build()
    pubs = {name: node.create_publisher(type(m), f'/smoke/{name}', 10) for name, m in msgs.items()}

    def tick() -> None:
        now = node.get_clock().now().to_msg()
        for name, m in msgs.items():
            m.header.stamp = now
            m.header.frame_id = 'smoke'
            pubs[name].publish(m)

    node.create_timer(0.05, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
