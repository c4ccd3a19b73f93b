"""acm-bench summary: the goals are judged from the numbers in the result files."""

from __future__ import annotations

import json

from acm_tools.bench_summary import summarize


def _row(db, rms=10.0, stops=0, worst=None):
    r = {'firing_db': db, 'rms_db': rms, 'end_stop_steps': stops}
    if worst is not None:
        r['firing_db_worst'] = worst
    return r


def _control(idle=21.0, s1500=34.0, fx1500=36.0):
    modes = ('shaped', 'naive', 'bias', 'fxlms')
    c = {
        'idle D 750 rpm': {m: _row(idle) for m in modes},
        'steady 1500 rpm': {m: _row(s1500) for m in modes},
        'steady 3000 rpm': {m: _row(40.0) for m in modes},
        'run-up 800-3000 rpm': {m: _row(20.0, worst=1.0) for m in modes},
    }
    c['steady 1500 rpm']['fxlms'] = _row(fx1500)
    c['run-up 800-3000 rpm']['fxlms'] = _row(18.0, worst=0.0)
    return c


def _goal(data, text):
    hits = [g for g in data['goals'] if g['goal'] == text]
    assert len(hits) == 1, text
    return hits[0]


def test_goals_follow_the_measured_numbers(tmp_path):
    (tmp_path / 'control.json').write_text(json.dumps(_control()))
    _, data = summarize(tmp_path)
    assert _goal(data, 'shaped: firing order at idle >= 30 dB')['met'] is False
    assert _goal(data, 'shaped within 3 dB of FxLMS, steady 1500 rpm')['met'] is True
    assert _goal(data, 'shaped better than FxLMS in the run-up')['met'] is True
    (tmp_path / 'control.json').write_text(json.dumps(_control(idle=31.0, fx1500=38.0)))
    text, data = summarize(tmp_path)
    assert _goal(data, 'shaped: firing order at idle >= 30 dB')['met'] is True
    assert _goal(data, 'shaped within 3 dB of FxLMS, steady 1500 rpm')['met'] is False
    assert '| paper (Lee & Lee, Fig. 18, idle) | 20 / 13 |' in text


def test_missing_files_are_named_not_guessed(tmp_path):
    text, data = summarize(tmp_path)
    assert data['goals'] == [] and 'control.json' in data['missing']
    assert 'Not run' in text


def test_a_node_over_the_memory_goal_or_growing_is_not_met(tmp_path):
    nodes = {'a': {'peak_rss_mb': 120.0, 'growth_mb_per_10min': 0.5, 'under_goal': True,
                   'flat': True},
             'b': {'peak_rss_mb': 120.0, 'growth_mb_per_10min': 9.0, 'under_goal': True,
                   'flat': False}}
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


def test_graph_speed_goal_carries_the_machine_reference(tmp_path):
    graph = {'realtime_factor': 1.6, 'nodes': {},
             'machine_reference': {'python_loop_s': 0.06, 'plant_core_s': 0.0042}}
    (tmp_path / 'graph.json').write_text(json.dumps(graph))
    _, data = summarize(tmp_path)
    g = _goal(data, 'full graph >= 5x faster than real time')
    assert g['met'] is False
    assert '1.6x' in g['measured'] and 'plant core 0.004 s' in g['measured']
