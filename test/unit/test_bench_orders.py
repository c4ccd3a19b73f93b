"""acm-bench orders: its frame figures, table and goal, its option check, and a short run."""

from __future__ import annotations

import json
import math

import pytest

from acm_tools.bench import cli, orders
from acm_tools.bench.summary_goals import orders_goals


def test_frames_give_the_median_and_the_worst_frame_and_when_it_was():
    off = [10.0, 10.0, 10.0, 10.0]
    on = [0.1, 1.0, 0.1, 0.01]  # 40, 20, 40, 60 dB
    f = orders._frames(off, on, 4.0)
    assert f['median_db'] == pytest.approx(40.0)
    assert f['worst_db'] == pytest.approx(20.0)
    assert f['worst_t_s'] == pytest.approx(5.5)  # the second 1 s frame from 4 s
    assert f['frames'] == 4


def _result(order4_db: float) -> dict:
    def cell(db):
        return {'median_db': db, 'worst_db': db - 2, 'worst_t_s': 10.5, 'frames': 59}

    top = {'centre_hz': 40.0, 'off_n_rms': 0.1, 'on_n_rms': 0.2, 'change_db': 6.0}
    variants = {
        name: {
            'order_2.0': cell(40.0),
            'order_4.0': cell(order4_db if '+4' in name else 1.0),
            'rms': cell(10.0),
            'largest_band_rise': top,
            'actuator_peak_n': 66.0,
            'end_stop_steps': 0,
        }
        for name in orders.VARIANTS
    }
    settings = {'goal_db': 30.0, 'duration_s': 63.0, 'enable_at_s': 3.0}
    return {'settings': settings, 'variants': variants}


@pytest.mark.parametrize(('order4_db', 'met'), [(31.0, True), (17.0, False)])
def test_the_goal_needs_both_orders_down_30_db_with_the_flux_drive(order4_db, met):
    goals: list = []
    orders_goals(_result(order4_db), goals)
    assert len(goals) == 1 and goals[0]['met'] is met
    assert f'flux 2+4: order 2 40.0 / 38.0 dB, order 4 {order4_db:.1f}' in goals[0]['measured']
    assert '60 s' in goals[0]['goal']


def test_the_table_has_a_row_per_variant():
    text = orders.orders_table(_result(17.0))
    rows = text.splitlines()[2:]
    assert [r.split(' | ')[0].strip('| ') for r in rows] == list(orders.VARIANTS)
    assert '17.0 / 15.0 dB' in rows[1] and '+6.0 dB at 40 Hz (0.20 N)' in rows[1]


@pytest.mark.parametrize('on', ['1', 'nan', '4000'])
def test_a_bad_on_time_is_one_line_and_exit_2(tmp_path, capsys, on):
    rc = cli.main(['orders', '--on', on, '--out', str(tmp_path / 'o')])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith('acm-bench orders: --on') and '\n' not in err
    assert not (tmp_path / 'o' / 'orders.json').exists()


@pytest.mark.slow
def test_a_short_run_cancels_the_4th_order_only_where_asked(tmp_path, capsys):
    assert cli.main(['orders', '--on', '4', '--out', str(tmp_path)]) == 0
    res = json.loads((tmp_path / 'orders.json').read_text())
    v = res['variants']
    assert set(v) == set(orders.VARIANTS)
    for r in v.values():
        assert all(math.isfinite(r[k]['median_db']) for k in ('order_2.0', 'order_4.0', 'rms'))
        assert r['end_stop_steps'] == 0
    assert v['flux 2']['order_4.0']['median_db'] < 5.0  # the firing order alone: not the 4th
    assert v['flux 2+4']['order_4.0']['median_db'] > 10.0
    assert v['flux 2+4']['order_2.0']['median_db'] > 30.0
    assert 'wrote' in capsys.readouterr().out
