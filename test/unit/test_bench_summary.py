"""acm-bench summary: the goals are judged from the numbers in the result files
(with the flux drive, the default; shaped beside it)."""

from __future__ import annotations

import json
import re

from acm_tools.bench.summary import readme_table, summarize

MODES = ('flux', 'shaped', 'naive', 'bias', 'fxlms')


def _row(db, rms=10.0, stops=0, worst=None):
    r = {'firing_db': db, 'rms_db': rms, 'end_stop_steps': stops}
    if worst is not None:
        r['firing_db_worst'] = worst
    return r


def _idle(median, worst, rms=11.0, stops=0):
    return {
        'firing_db_median': median,
        'firing_db_worst': worst,
        'worst_frame_s': [17.0, 18.0],
        'rms_db_median': rms,
        'rms_db_worst': rms - 1.0,
        'passive_order_n': 34.4,
        'passive_rms_n': 25.7,
        'residual_order_median_n': 0.4,
        'frames': 59,
        'end_stop_steps': stops,
    }


def _control(
    idle=38.0,
    idle_worst=35.6,
    s1500=34.0,
    fx1500=36.0,
    flux_runup=22.0,
    plus10=30.0,
    v12=28.0,
    shaped_1500=33.0,
):
    c = {
        'idle D 750 rpm': {m: _row(20.0) for m in MODES},
        'steady 1500 rpm': {m: _row(s1500) for m in MODES},
        'steady 3000 rpm': {m: _row(40.0) for m in MODES},
        'run-up 800-3000 rpm': {m: _row(20.0, worst=1.0) for m in MODES},
        'idle, plant +10 %': {m: _row(19.0) for m in MODES},
        'idle, plant -10 %': {m: _row(21.0) for m in MODES},
        'idle, 12 V supply': {m: _row(18.0) for m in MODES},
    }
    c['steady 1500 rpm']['fxlms'] = _row(fx1500)
    c['steady 1500 rpm']['shaped'] = _row(shaped_1500)
    c['run-up 800-3000 rpm']['fxlms'] = _row(18.0, worst=0.0)
    c['run-up 800-3000 rpm']['flux'] = _row(flux_runup, worst=4.0)
    c['idle, plant +10 %']['flux'] = _row(plus10)
    c['idle, plant -10 %']['flux'] = _row(33.0)
    c['idle, 12 V supply']['flux'] = _row(v12)
    c['long_idle'] = {
        'window': {'text': '1 s frames 4-63 s', 'frame_s': 1.0},
        'flux': _idle(idle, idle_worst),
        'shaped': _idle(18.0, 3.5, rms=9.0),
        'fxlms': _idle(25.0, 20.0),
    }
    return c


def _goal(data, text):
    hits = [g for g in data['goals'] if g['goal'] == text]
    assert len(hits) == 1, text
    return hits[0]


IDLE_GOAL = 'firing order at idle >= 30 dB (median 1 s frame over 60 s)'
ROBUST_GOAL = 'plant +-10 % and 12 V supply: >= 25 dB at idle'
AS_SHAPED = 'run-up and 1500/3000 rpm at least as good as shaped'


def test_goals_are_judged_with_the_flux_drive(tmp_path):
    (tmp_path / 'control.json').write_text(json.dumps(_control()))
    text, data = summarize(tmp_path)
    g = _goal(data, IDLE_GOAL)
    assert g['met'] is True  # flux 38 dB, although shaped has 18
    assert g['measured'].startswith('flux 38.0 dB') and 'shaped 18.0 dB' in g['measured']
    assert 'fxlms 25.0 dB' in g['measured']
    w = _goal(data, 'worst 1 s frame >= 25 dB')
    assert w['met'] is True and 'at 17-18 s' in w['measured']
    assert _goal(data, 'RMS at idle >= 13 dB')['met'] is False  # 11 dB
    r = _goal(data, ROBUST_GOAL)
    assert r['met'] is True  # flux 30 / 33 / 28 dB, shaped 19 / 21 / 18
    assert 'plant +10 %: 30.0' in r['measured'] and '(shaped 19.0, 21.0, 18.0 dB)' in r['measured']
    assert _goal(data, AS_SHAPED)['met'] is True  # 22 >= 20, 34 >= 33, 40 >= 40
    assert _goal(data, 'flux within 3 dB of FxLMS, steady 1500 rpm')['met'] is True
    assert _goal(data, 'flux better than FxLMS in the run-up')['met'] is True
    # The 60 s idle is its own table, not an operating point of the main one.
    assert '| long_idle |' not in text
    assert '| flux | 38.0 / 35.6 | 17-18 s | 11.0 / 10.0 | 34.4 / 25.7 | no |' in text
    assert '| shaped | 18.0 / 3.5 |' in text
    assert '| paper (Lee & Lee, Fig. 18, idle) | | | 20 / 13 | | | | |' in text


def test_goals_fail_where_the_flux_numbers_do(tmp_path):
    (tmp_path / 'control.json').write_text(
        json.dumps(_control(idle=29.0, idle_worst=24.0, fx1500=38.0, flux_runup=17.0, v12=24.9))
    )
    _, data = summarize(tmp_path)
    assert _goal(data, IDLE_GOAL)['met'] is False
    assert _goal(data, 'worst 1 s frame >= 25 dB')['met'] is False
    assert _goal(data, ROBUST_GOAL)['met'] is False  # 12 V: 24.9 dB
    assert _goal(data, AS_SHAPED)['met'] is False  # run-up 17 < 20 (shaped)
    assert _goal(data, 'flux within 3 dB of FxLMS, steady 1500 rpm')['met'] is False
    assert _goal(data, 'flux better than FxLMS in the run-up')['met'] is False  # 17 < 18
    c = _control()
    c['long_idle']['flux']['end_stop_steps'] = 3  # 38 dB, but the runner hit a pole
    (tmp_path / 'control.json').write_text(json.dumps(c))
    _, data = summarize(tmp_path)
    g = _goal(data, IDLE_GOAL)
    assert g['met'] is False and 'runner snapped' in g['measured']


def test_without_the_long_idle_or_the_flux_runs_the_goals_are_not_judged(tmp_path):
    c = _control()
    del c['long_idle']
    for row in c.values():
        row.pop('flux')
    (tmp_path / 'control.json').write_text(json.dumps(c))
    _, data = summarize(tmp_path)
    assert _goal(data, IDLE_GOAL)['met'] is None
    assert _goal(data, ROBUST_GOAL)['met'] is None
    assert _goal(data, AS_SHAPED)['met'] is None


def _pull(flux_ms=0.0, sensed_ms=1.3):
    def r(ms):
        return {'end_stop_steps': round(ms / 5e-3), 'contact_ms': ms, 'firing_db': 10.0}

    return {
        'idle D 750 rpm': {'flux': r(0.0), 'sensed': r(0.0), 'fixed_limit': r(0.0)},
        '700 rpm, load 0.8, seed 2': {
            'flux': r(flux_ms),
            'sensed': r(sensed_ms),
            'fixed_limit': r(2500.0),
        },
    }


PULL_GOAL = 'no pole contact in the pull-in sweep with the default drive'


def test_pullin_goal_is_the_flux_drives_contact(tmp_path):
    (tmp_path / 'pullin.json').write_text(json.dumps(_pull()))
    _, data = summarize(tmp_path)
    g = _goal(data, PULL_GOAL)
    assert g['met'] is True  # shaped touched, flux did not
    assert g['measured'].startswith('flux: contact in 0 of 2 cases')
    assert 'shaped with runner sensing: contact in 1 of 2 cases (longest 1.30 ms' in g['measured']
    assert 'the fixed limit it replaced: contact in 1 of 2' in g['measured']
    (tmp_path / 'pullin.json').write_text(json.dumps(_pull(flux_ms=0.5)))
    _, data = summarize(tmp_path)
    g = _goal(data, PULL_GOAL)
    assert g['met'] is False and 'longest 0.50 ms, 700 rpm, load 0.8, seed 2' in g['measured']
    old = {n: {k: v for k, v in r.items() if k != 'flux'} for n, r in _pull().items()}
    (tmp_path / 'pullin.json').write_text(json.dumps(old))
    _, data = summarize(tmp_path)
    assert _goal(data, PULL_GOAL)['met'] is None


def test_readme_table_heads_with_flux_shaped_fxlms_and_names_commit_and_date(tmp_path):
    assert readme_table(tmp_path) is None
    (tmp_path / 'control.json').write_text(json.dumps(_control()))
    (tmp_path / 'pullin.json').write_text(json.dumps(_pull()))
    text = readme_table(tmp_path, commit='abc1234', day='2025-01-02')
    lines = text.splitlines()
    assert lines[0].startswith('| | paper (Lee & Lee, Fig. 18) | flux (default) | shaped')
    assert (
        '| firing order at idle, median frame (60 s, 1 s frames) | 20 dB | 38.0 dB | '
        '18.0 dB | 25.0 dB | >= 30 dB |' in lines
    )
    assert (
        '| firing order at idle, worst 1 s frame | - | 35.6 dB | 3.5 dB | 20.0 dB | '
        '>= 25 dB |' in lines
    )
    assert (
        '| RMS at idle, median 1 s frame | 13 dB | 11.0 dB | 9.0 dB | 11.0 dB | >= 13 dB |'
        in lines
    )
    assert any(
        x.startswith(
            '| run-up 800-3000 rpm, mean / worst 0.2 s frame | - | 22.0 / 4.0 dB | 20.0 / 1.0 dB |'
        )
        for x in lines
    )
    assert any(x.startswith('| firing order, idle, 12 V supply | - | 28.0 dB |') for x in lines)
    assert any(
        x.startswith(
            '| pull-in sweep: cases with the runner on a pole face | - | 0 of 2 | 1 of 2 |'
        )
        for x in lines
    )
    assert lines[-1].startswith('Commit abc1234, 2025-01-02')
    assert lines[-2] == ''
    # Without a commit given: git's short hash of this checkout, or 'unknown'.
    assert re.match(
        r'Commit ([0-9a-f]{4,40}|unknown), \d{4}-\d\d-\d\d ',
        readme_table(tmp_path).splitlines()[-1],
    )


def test_missing_files_are_named_not_guessed(tmp_path):
    text, data = summarize(tmp_path)
    assert data['goals'] == [] and 'control.json' in data['missing']
    assert 'Not run' in text


def test_a_node_over_the_memory_goal_or_growing_is_not_met(tmp_path):
    nodes = {
        'a': {'peak_rss_mb': 120.0, 'growth_mb_per_10min': 0.5, 'under_goal': True, 'flat': True},
        'b': {'peak_rss_mb': 120.0, 'growth_mb_per_10min': 9.0, 'under_goal': True, 'flat': False},
    }
    (tmp_path / 'memory.json').write_text(json.dumps({'sim_time_s': 600.0, 'nodes': nodes}))
    _, data = summarize(tmp_path)
    met = {g['goal'].split(':')[0]: g['met'] for g in data['goals']}
    assert met == {'a': True, 'b': False}


def test_summary_of_a_folder_without_results_is_one_line_and_exit_2(tmp_path, capsys):
    from acm_tools.bench import main

    assert main(['summary', '--out', str(tmp_path / 'none')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'no benchmark results' in err[0]
    assert not (tmp_path / 'none').exists()
    assert main(['memory', '--duration', '0', '--out', str(tmp_path / 'm')]) == 2
    assert main(['plant', '--block-s', '0.5', '--out', str(tmp_path / 'p')]) == 2
    assert not (tmp_path / 'p').exists()


def test_graph_speed_goal_carries_the_machine_reference(tmp_path):
    graph = {
        'realtime_factor': 1.6,
        'nodes': {},
        'machine_reference': {'python_loop_s': 0.06, 'plant_core_s': 0.0042},
    }
    (tmp_path / 'graph.json').write_text(json.dumps(graph))
    _, data = summarize(tmp_path)
    g = _goal(data, 'full graph >= 5x faster than real time')
    assert g['met'] is False
    assert '1.6x' in g['measured'] and 'plant core 0.004 s' in g['measured']


def test_graph_speed_goal_shows_the_longer_blocks_beside_the_default(tmp_path):
    (tmp_path / 'graph.json').write_text(json.dumps({'realtime_factor': 2.4, 'nodes': {}}))
    ref = {'python_loop_s': 0.09, 'plant_core_s': 0.007}  # a slow spell of the machine
    (tmp_path / 'graph_20ms.json').write_text(
        json.dumps({'realtime_factor': 4.1, 'nodes': {}, 'machine_reference': ref})
    )
    _, data = summarize(tmp_path)
    g = _goal(data, 'full graph >= 5x faster than real time')
    assert g['met'] is False  # judged on the default 10 ms blocks
    assert g['measured'].startswith('2.4x') and 'with 20 ms blocks' in g['measured']
    assert '4.1x (Python loop 0.090 s)' in g['measured']


def test_the_robustness_goal_goes_by_the_60_s_runs_where_there_are_any(tmp_path):
    c = _control(plus10=30.0, v12=28.0)  # the 2 s windows alone would meet it
    c['long_idle']['flux, plant +10 %'] = _idle(31.0, 27.0)
    c['long_idle']['flux, plant -10 %'] = _idle(36.0, 30.0)
    c['long_idle']['flux, 12 V supply'] = _idle(24.0, 20.0)  # 60 s says no
    (tmp_path / 'control.json').write_text(json.dumps(c))
    _, data = summarize(tmp_path)
    g = _goal(data, ROBUST_GOAL + ' (median 1 s frame, 60 s)')
    assert g['met'] is False and '12 V supply: 24.0 (worst 20.0)' in g['measured']
    c['long_idle']['flux, 12 V supply'] = _idle(33.0, 30.0)
    (tmp_path / 'control.json').write_text(json.dumps(c))
    _, data = summarize(tmp_path)
    assert _goal(data, ROBUST_GOAL + ' (median 1 s frame, 60 s)')['met'] is True
    table = readme_table(tmp_path, commit='abc1234', day='2026-12-16')
    assert '| firing order, idle, 12 V supply: flux median / worst 1 s frame over 60 s' in table
    assert '33.0 / 30.0 dB' in table


def test_the_wall_clock_run_is_judged_on_p99_max_and_late_commands(tmp_path):
    rt = {
        'duration_s': 60.0,
        'latency_median_ms': 2.0,
        'latency_p99_ms': 2.9,
        'latency_max_ms': 9.0,
        'late': 0,
        'over_one_block': 0,
        'missing': 0,
    }

    def goal(**change):
        (tmp_path / 'realtime.json').write_text(json.dumps({**rt, **change}))
        _, data = summarize(tmp_path)
        (row,) = [g for g in data['goals'] if g['goal'].startswith('wall-clock graph')]
        return row

    assert goal()['met'] is True
    assert 'p99 2.9 ms, max 9.0 ms; 0 late' in goal()['measured']
    assert goal(latency_p99_ms=3.1)['met'] is False
    assert goal(latency_max_ms=12.0)['met'] is False
    assert goal(late=1)['met'] is False
    assert goal(missing=2)['met'] is False
    # The amplifier's own count of the time it held no command.
    assert goal(amplifier_starved_ms=0.0)['met'] is True
    assert 'the amplifier without a command 0 ms' in goal(amplifier_starved_ms=0.0)['measured']
    assert goal(amplifier_starved_ms=2.5)['met'] is False
    # The path's two stages, where the run split them.
    stages = {
        'estimator': {'median_ms': 1.1, 'p99_ms': 1.9, 'max_ms': 4.0},
        'controller': {'median_ms': 0.8, 'p99_ms': 1.2, 'max_ms': 5.0},
    }
    text = goal(stages_ms=stages)['measured']
    assert 'CAS block to estimate median 1.1 / p99 1.9 ms' in text
    assert 'estimate to command median 0.8 / p99 1.2 ms' in text


def test_the_demo_with_its_recorder_is_judged_against_the_graph_alone(tmp_path):
    graph = {'realtime_factor': 2.0, 'nodes': {}}
    (tmp_path / 'graph.json').write_text(json.dumps(graph))
    log = tmp_path / 'demo' / 'logs' / 'engine_sim.log'
    log.parent.mkdir(parents=True)

    def goal(wall_s):
        log.write_text(
            '[INFO] [1.0] [engine_sim]: engine_sim: simulated 6.000 s in '
            f'{wall_s:.3f} s wall (x real time), 0 deadline misses, 1.0 s CPU\n'
        )
        _, data = summarize(tmp_path)
        (row,) = [g for g in data['goals'] if g['goal'].startswith('acm-demo with its recorder')]
        return row

    assert goal(3.6)['met'] is True  # 1.67x against 2x: 0.83
    assert '1.67x against 2.00x without it: 0.83' in goal(3.6)['measured']
    assert goal(4.0)['met'] is False  # 1.5x: 0.75


def test_the_second_engine_is_judged_at_1_deg_and_at_1_5_deg_only_at_3000_rpm():
    from acm_tools.bench.summary_goals import second_engine_goals

    def point(amp, phase):
        return {'vs_truth': {'own map': {'amplitude_p95_pct': amp, 'phase_p95_deg': phase}}}

    goals: list = []
    second_engine_goals(
        {
            'points': {
                'idle D 750 rpm': point(0.9, 0.9),
                'steady 3000 rpm': point(1.5, 1.2),
                'run-up 800-3000 rpm': point(1.5, 1.2),
                'steady 1500 rpm': point(2.5, 0.5),
            }
        },
        goals,
    )
    met = {g['goal'].rsplit(', ', 1)[1]: g['met'] for g in goals}
    assert met == {
        'idle D 750 rpm': True,
        'steady 3000 rpm': True,  # 1.5 deg there
        'run-up 800-3000 rpm': False,  # 1 deg through the run-up
        'steady 1500 rpm': False,
    }
    assert '1.5 deg' in goals[1]['goal'] and '1 deg' in goals[2]['goal']
    second_engine_goals(None, goals)  # an estimator run without the second engine
    assert len(goals) == 4


def test_the_wheel_goals_carry_the_timer_bound_where_there_is_one():
    from acm_tools.bench.summary_goals import wheel_goals

    avg = {'amplitude_p95_pct': 5.8, 'phase_p95_deg': 2.85}
    point = {'variants': {'learned': {'averaged': avg}}}
    bound = {'amplitude_rms_pct': 4.0, 'phase_rms_deg': 2.29}
    rows = [
        {
            'condition': '10 us, 0.05 deg',
            'points': {
                'steady 3000 rpm': {**point, 'timer_bound': bound},
                'run-up 800-3000 rpm': point,
            },
        }
    ]
    goals: list = []
    wheel_goals(rows, goals)
    steady, runup = goals
    assert steady['met'] is False and '1.5 deg' in steady['goal']
    assert steady['measured'] == (
        '5.8 % / 2.85 deg (the timer alone: 4.0 % / 2.29 deg RMS at best)'
    )
    assert runup['measured'] == '5.8 % / 2.85 deg'


def test_the_wheel_goals_give_the_error_in_newton_and_the_least_force():
    from acm_tools.bench.summary_goals import wheel_goals

    avg = {
        'amplitude_p95_pct': 6.8,
        'phase_p95_deg': 2.62,
        'error_p95_n': 0.071,
        'true_amplitude_n': 7.68,
        'true_amplitude_min_n': 0.427,
        'rpm_at_min_amplitude': 2374.2,
    }
    point = {'variants': {'learned': {'averaged': avg}}}
    rows = [
        {'condition': '1 us', 'points': {'steady 1500 rpm': point, 'run-up 800-3000 rpm': point}}
    ]
    goals: list = []
    wheel_goals(rows, goals)
    steady, runup = goals
    assert steady['measured'] == '6.8 % / 2.62 deg, 0.071 N of a force of 7.68 N (least 0.43 N)'
    assert runup['measured'] == (
        '6.8 % / 2.62 deg, 0.071 N of a force of 7.68 N (least 0.43 N at 2374 rpm)'
    )
    assert runup['met'] is False


def test_the_controller_goal_shows_its_core_and_the_fifo_run_beside(tmp_path):
    node = {'loop_cpu_ms_per_block': 2.0, 'peak_rss_mb': 80.0}
    graph = {'realtime_factor': 2.0, 'nodes': {'controller': node}}
    (tmp_path / 'graph.json').write_text(json.dumps(graph))
    calls = {
        'on_coil_sense': {'calls': 10, 'per_block_us': 200.0},
        'on_estimate': {'calls': 10, 'per_block_us': 100.0},
        'command': {'calls': 10, 'per_block_us': 400.0},
        'design': {'calls': 1, 'median_us': 420.0, 'max_us': 600.0, 'per_block_us': 40.0},
    }
    core = {'runs': {'13.5 V': {'blocks': 10, 'calls': calls}}}
    (tmp_path / 'core.json').write_text(json.dumps(core))
    rt = {
        'duration_s': 60.0,
        'latency_median_ms': 3.0,
        'latency_p99_ms': 8.0,
        'latency_max_ms': 20.0,
        'late': 0,
        'over_one_block': 0,
        'missing': 0,
    }
    (tmp_path / 'realtime.json').write_text(json.dumps(rt))
    fifo = {**rt, 'latency_median_ms': 2.5, 'latency_p99_ms': 6.0, 'fifo_priority': 10}
    (tmp_path / 'realtime_fifo.json').write_text(json.dumps(fifo))
    _, data = summarize(tmp_path)
    rows = {g['goal']: g for g in data['goals']}
    ctl = rows['controller <= 1 ms CPU a block in the full graph (process, block loop)']
    assert '13.5 V 0.70 ms a block, a design median 0.42 / max 0.60 ms' in ctl['measured']
    (wall,) = [g for g in data['goals'] if g['goal'].startswith('wall-clock graph')]
    assert 'with SCHED_FIFO (priority 10): median 2.5 ms, p99 6.0 ms' in wall['measured']
    assert wall['met'] is False  # judged on the default scheduler's run


def _hardware() -> dict:
    from acm_tools.bench.hardware import summarise

    rows = [
        {
            'mode': m,
            'ambient_c': t,
            'label': f'{m}{k}',
            'firing_db_median': base + k,
            'firing_db_worst': base + k - 3.0,
            'collapsed_frames': int(base + k < 12.0),
            'copper_loss_w': 20.0,
            'copper_c_max': 60.0,
            'headroom_v_min': 0.4,
        }
        for m, base in (('flux', 27.0), ('shaped', 10.0), ('fxlms', 30.0))
        for t in (-20.0, 23.0)
        for k in range(5)
    ]
    return {
        'units': 5,
        'first_seed': 0,
        'temperatures_c': [-20.0, 23.0],
        'drives': ['flux', 'shaped', 'fxlms'],
        'on_s': 20.0,
        'collapse_db': 10.0,
        'rows': rows,
        'summary': summarise(rows),
    }


def test_the_population_of_real_units_is_judged_and_heads_beside_the_ideal_plant(tmp_path):
    from acm_tools.bench.hardware import summarise

    (tmp_path / 'control.json').write_text(json.dumps(_control()))
    (tmp_path / 'hardware.json').write_text(json.dumps(_hardware()))
    text, data = summarize(tmp_path)
    assert '## A population of real units' in text
    flux = [g for g in data['goals'] if g['goal'].startswith('flux, 5 drawn units')]
    assert len(flux) == 2 and all(g['met'] is False for g in flux)  # median 29 < 30 dB
    assert 'median 29.0 dB, 10th percentile 27.4 dB, worst unit 27.0 dB' in flux[0]['measured']
    beside = [g for g in data['goals'] if g['goal'].startswith('shaped, 5 drawn units')]
    assert beside and all(g['met'] is None for g in beside)
    lines = readme_table(tmp_path, commit='abc1234', day='2026-12-24').splitlines()
    pop = [x for x in lines if '5 units at 23 degC, 13.5 V' in x]
    assert len(pop) == 1
    assert '| 29.0 / 27.4 / 27.0 dB; 0 | 12.0 / 10.4 / 10.0 dB; 2 |' in pop[0]
    assert 'The other rows: the ideal plant.' in lines[-1]
    assert not any('plant +10 %' in x for x in lines)  # (the drawn units replace them)
    assert not any('24 V' in x for x in lines)
    # The population on 24 V (the flux drive only) joins the summary and the table.
    boost = _hardware()
    boost['rows'] = [{**r, 'firing_db_median': r['firing_db_median'] + 5.0} for r in boost['rows']]
    boost['rows'] = [r for r in boost['rows'] if r['mode'] == 'flux']
    boost.update(supply_voltage_v=24.0, drives=['flux'], summary=summarise(boost['rows']))
    (tmp_path / 'hardware_24v.json').write_text(json.dumps(boost))
    text, data = summarize(tmp_path)
    assert '## The population on 24 V' in text
    on24 = [
        g for g in data['goals'] if g['goal'].startswith('flux, 5 drawn units at 23 degC on 24')
    ]
    assert len(on24) == 1 and on24[0]['met'] is True and 'median 34.0 dB' in on24[0]['measured']
    lines = readme_table(tmp_path, commit='abc1234', day='2026-12-24').splitlines()
    (row24,) = [x for x in lines if '5 units at 23 degC, 24 V' in x]
    assert '| 34.0 / 32.4 / 32.0 dB; 0 | - | - |' in row24
    assert 'on 13.5 V and on 24 V (flux)' in lines[-1]


def _stiffness_row(f: float, ratio: float, need: float, bound: float) -> dict:
    return {
        'frequency_hz': f,
        'ratio': ratio,
        'meets_goal': ratio <= 0.25,
        'actuator_force_required_n': need,
        'bound_n': bound,
        'shortfall': '' if ratio <= 0.25 else 'supply' if need > bound else 'method',
    }


def _study() -> dict:
    flux = [
        _stiffness_row(20.0, 0.0003, 57.0, 149.0),
        _stiffness_row(50.0, 0.18, 62.0, 54.0),
        _stiffness_row(100.0, 0.78, 87.0, 29.0),
    ]
    shaped = [_stiffness_row(20.0, 0.054, 57.0, 73.0), _stiffness_row(100.0, 0.61, 87.0, 36.0)]
    runs = [
        {'settings': {'mode': 'flux', 'amplitude_m': 1e-4}, 'rows': flux},
        {'settings': {'mode': 'shaped', 'amplitude_m': 1e-4}, 'rows': shaped},
        {'settings': {'mode': 'flux', 'amplitude_m': 2e-4}, 'rows': flux[:1]},
    ]
    return {'runs': runs, 'headline': {'mode': 'flux', 'amplitude_m': 1e-4}, 'rows': flux}


def test_the_stiffness_row_and_the_frequency_from_which_the_supply_binds():
    from acm_tools.bench.summary import stiffness_cells, supply_binds_above

    st = _study()
    assert stiffness_cells(st, ('flux', 'shaped', 'bias')) == [
        '0.0003 / 0.18 / 0.78',
        '0.054 / - / 0.61',
        '-',
    ]
    # from the first step where the model asks for more than the drive's bound, not where
    # the goal is first missed (50 Hz meets 1/4 on 54 of the 62 N)
    assert supply_binds_above(st) == 50.0
    assert stiffness_cells({'rows': []}, ('flux',)) == [] and supply_binds_above(None) is None


def test_the_table_names_the_commits_its_benchmarks_recorded(tmp_path, monkeypatch):
    from acm_tools.bench import common
    from acm_tools.bench.summary import commit_text

    (tmp_path / 'control.json').write_text(json.dumps(_control()))
    monkeypatch.setattr(common, 'source_commit', lambda: 'abc1234')
    common.record_commit(tmp_path, 'control.json')
    common.record_commit(tmp_path, 'pullin.json')
    assert commit_text(tmp_path) == 'Commit abc1234'
    assert (
        readme_table(tmp_path, day='2026-12-25')
        .splitlines()[-1]
        .startswith('Commit abc1234, 2026-12-25 (')
    )
    monkeypatch.setattr(common, 'source_commit', lambda: 'def5678+dirty')
    common.record_commit(tmp_path, 'hardware.json')
    common.record_commit(tmp_path, 'other.json')  # (not an input of the table)
    assert commit_text(tmp_path) == 'Commits abc1234 (control, pullin), def5678+dirty (hardware)'
    assert commit_text(tmp_path, 'fff0000') == 'Commit fff0000'


def test_source_commit_names_this_checkout():
    import re

    from acm_tools.bench.common import source_commit

    # (the suite runs from a git checkout: HEAD's short hash, +dirty with src/ changed)
    assert re.fullmatch(r'[0-9a-f]{7,40}(\+dirty)?', source_commit())
