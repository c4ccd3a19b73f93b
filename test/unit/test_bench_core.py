"""acm-bench core: the timing wrappers time each call and leave the functions as they were."""

from __future__ import annotations

import sys
import types

from acm_tools.bench import main
from acm_tools.bench.core import _stats, timed


def test_timed_calls_are_counted_and_the_originals_put_back(monkeypatch):
    mod = types.ModuleType('probe_mod')

    class Probe:
        def work(self, x):
            return 2 * x

    def free(x):
        return x + 1

    mod.Probe, mod.free = Probe, free
    work = Probe.work
    monkeypatch.setitem(sys.modules, 'probe_mod', mod)
    entries = (('work', 'probe_mod', 'Probe', 'work'), ('free', 'probe_mod', None, 'free'))
    with timed(entries) as times:
        assert Probe().work(3) == 6 and Probe().work(4) == 8
        assert mod.free(1) == 2
    assert len(times['work']) == 2 and len(times['free']) == 1
    assert all(t >= 0.0 for t in times['work'])
    assert Probe.work is work and mod.free is free
    assert Probe().work(5) == 10 and len(times['work']) == 2  # no longer timed


def test_stats_per_call_and_per_block():
    st = _stats([1e-4, 2e-4, 3e-4], blocks=6)
    assert st['calls'] == 3 and st['median_us'] == 200.0 and st['max_us'] == 300.0
    assert st['per_block_us'] == 100.0
    assert _stats([], blocks=6) == {'calls': 0}


def test_a_bad_duration_gives_one_line_and_exit_2(tmp_path, capsys):
    assert main(['core', '--duration', '-1', '--out', str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        'acm-bench: --duration -1: expected a sim time > 0 s'
    ]
