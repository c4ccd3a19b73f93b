"""The simulators' and the controller's ahead-of-time kernels against numba's JIT of the same code.

``tools/setup.sh`` builds ``acm_plant_sim.core._aot_kernels`` and
``acm_controller.core._aot_kernels``; these tests run the engine and mount
cores, and the controller's runner sensing, harmonic sums and flux-drive design, once with each
kind of kernel, each in its own interpreter (the choice is made at import), and
require identical outputs, and that the ahead-of-time process never loads numba.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

_SCRIPT = textwrap.dedent("""
    import dataclasses, hashlib, json, sys
    import numpy as np
    from acm_plant_sim.core import engine, kernels, mount_plant
    from acm_model.params import load_actuator_params, load_mount_params

    def digest(blocks):
        h = hashlib.sha256()
        for b in blocks:
            for f in dataclasses.fields(b):
                h.update(np.ascontiguousarray(getattr(b, f.name)).tobytes())
        return h.hexdigest()

    sim = engine.EngineSimulator(engine.EngineSettings(
        scenario='runup', seed=5, edge_jitter_std_ns=500.0, combustion_cov=0.03,
        fault_kind='dropout', fault_time_s=0.3, dropout_duration_s=0.05))
    eng = [sim.advance(k * 10_000_000) for k in range(1, 61)]
    mp, ap = load_mount_params(), load_actuator_params()
    settings = mount_plant.MountSettings(chassis='mass_spring', carrier_frequency_hz=3000.0)
    plant = mount_plant.MountPlant(settings, mp, ap)
    mnt = []
    for k in range(60):
        s = k * 10_000_000
        t = (s + np.arange(200) * 5e4) * 1e-9
        wave = np.sin(2 * np.pi * 25.0 * t)
        if k < 45:  # the last blocks without a command: the fail-safe ramp
            plant.schedule.offer(start_ns=s, rate_hz=20000.0, current_1_a=1.5 + 1.4 * wave,
                                 current_2_a=1.5 - 1.4 * wave, voltage_ff_1_v=np.zeros(0),
                                 voltage_ff_2_v=np.zeros(0), enable=True)
        mnt.append(plant.advance(s, s + 10_000_000, x_start_ns=s, x_rate_hz=20000.0,
                                 x_m=2e-4 * wave))
    print(json.dumps({'status': kernels.status(), 'numba': 'numba' in sys.modules,
                      'engine': digest(eng), 'mount': digest(mnt),
                      'stops': sum(b.end_stop_steps for b in mnt),
                      'failsafe': sum(b.failsafe_steps for b in mnt)}))
""")

_CONTROLLER_SCRIPT = textwrap.dedent("""
    import hashlib, json, sys
    import numpy as np
    from acm_controller.core import kernels
    from acm_controller.core.force import CrankReference, harmonic_sum
    from acm_controller.core.runner_sense import RunnerSensing
    from acm_model.params import load_actuator_params

    act = load_actuator_params()
    sensing = RunnerSensing(act, orders=(0.0, 1.0, 2.0, 4.0), learning_s=0.2, margin=1.5,
                            hold_s=0.2)
    crank = CrankReference(stamp_ns=0, angle_rad=0.3, speed_rad_s=2 * np.pi * 12.5)
    fs, n = 20000.0, 200
    l0, g0, r = act.coil_inductance_h, act.nominal_gap_m, act.coil_resistance_ohm
    h = hashlib.sha256()
    taught = 0
    for b in range(40):
        t = (b * n + np.arange(n + 1)) / fs
        x = 4e-5 * np.sin(2 * np.pi * 25 * t) + 1e-5 * np.sin(2 * np.pi * 12.5 * t + 1.0)
        wave = np.sin(2 * np.pi * 25 * t)
        i1, i2 = 1.5 + 1.3 * wave, 1.5 - 1.3 * wave
        lam1, lam2 = l0 * g0 * i1 / (g0 - x), l0 * g0 * i2 / (g0 + x)
        v1 = 1.02 * r * 0.5 * (i1[:-1] + i1[1:]) + np.diff(lam1) * fs  # copper 2 % warm
        v2 = r * 0.5 * (i2[:-1] + i2[1:]) + np.diff(lam2) * fs
        start = round(b * n * 1e9 / fs)
        sensing.note_window(start, fs, np.zeros(n))
        taught += sensing.on_sense(start, fs, v1, v2, i1[:-1], i2[:-1], active=True, crank=crank)
        h.update(sensing.runner_m.tobytes())
        h.update(np.array(sensing.observer.resistance_ohm).tobytes())
        h.update(harmonic_sum(sensing.orders, sensing.runner_m, crank.angle_at(start, n, fs)))
    # The flux drive's design loops: the hand-over search, and at 12 V the voltage-limited
    # tracking of the pre-distorted plan.
    from acm_controller.core import force
    from acm_controller.core.flux_drive import design_flux_drive
    from acm_model.params import load_mount_params

    ph = force.phasors_from_actuator_force(load_mount_params(), orders=[2.0, 4.0],
                                           actuator_n=[60.0 + 10j, 5.0], speed_rad_s=78.5)
    for supply in (13.5, 12.0, 8.0):
        d = design_flux_drive(act, ph, supply_voltage_v=supply, voltage_margin=0.03)
        h.update(repr((d.force_scale, d.hand_over_n, d.peak_voltage_v, d.correction)).encode())
    print(json.dumps({'status': kernels.status(), 'numba': 'numba' in sys.modules,
                      'digest': h.hexdigest(), 'taught': int(taught),
                      'offset_m': sensing.offset_m}))
""")

pytestmark = pytest.mark.slow  # separate interpreters with numba, twice per case


def _run(mode: str, script: str = _SCRIPT) -> dict:
    env = dict(os.environ, ACM_KERNELS=mode)
    r = subprocess.run(
        [sys.executable, '-c', script], env=env, capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.fixture(scope='module')
def runs():
    return _run('aot'), _run('jit')


@pytest.fixture(scope='module')
def controller_runs():
    return _run('aot', _CONTROLLER_SCRIPT), _run('jit', _CONTROLLER_SCRIPT)


@pytest.mark.parametrize('build', ['acm_plant_sim.build_kernels', 'acm_controller.build_kernels'])
def test_aot_build_is_current(build):
    r = subprocess.run(
        [sys.executable, '-m', build, '--check'],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr


def test_controller_aot_and_jit_sense_the_same_runner(controller_runs):
    aot, jit = controller_runs
    assert 'ahead-of-time' in aot['status'] and not aot['numba']
    assert 'JIT' in jit['status'] and jit['numba']
    assert aot['taught'] >= 30  # the runner was sensed and taught in most blocks
    assert aot['digest'] == jit['digest']
    assert aot['offset_m'] == jit['offset_m']


def test_aot_process_loads_no_numba(runs):
    aot, jit = runs
    assert 'ahead-of-time' in aot['status'] and not aot['numba']
    assert 'JIT' in jit['status'] and jit['numba']


def test_aot_and_jit_give_identical_outputs(runs):
    aot, jit = runs
    assert aot['failsafe'] > 0  # the scenario reaches the fail-safe branch
    assert aot['engine'] == jit['engine']
    assert aot['mount'] == jit['mount']
    assert aot['stops'] == jit['stops']


def test_unknown_kernel_mode_is_one_clear_error():
    env = dict(os.environ, ACM_KERNELS='fast')
    r = subprocess.run(
        [sys.executable, '-c', 'import acm_plant_sim.core.engine'],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode != 0
    assert "ACM_KERNELS='fast'" in r.stderr
    assert 'Traceback' not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_required_aot_kernels_that_are_stale_stop_with_one_line(tmp_path):
    # A copy of the package whose kernel source differs from the build's hash.
    import shutil

    import acm_plant_sim

    pkg = tmp_path / 'acm_plant_sim'
    shutil.copytree(os.path.dirname(acm_plant_sim.__file__), pkg)
    engine = pkg / 'core' / 'engine.py'
    engine.write_text(engine.read_text() + '\n# edited\n')
    env = dict(
        os.environ,
        ACM_KERNELS='aot',
        PYTHONPATH=f'{tmp_path}{os.pathsep}{os.environ.get("PYTHONPATH", "")}',
    )
    r = subprocess.run(
        [sys.executable, '-c', 'import acm_plant_sim.core.engine'],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert r.returncode != 0
    assert 'built from other sources' in r.stderr
    assert 'Traceback' not in r.stderr
