"""acm-bench pullin: the flux / shaped table and counts, --margins parsing and the
trade-off table (pure parts)."""

from __future__ import annotations

import pytest

from acm_tools.bench.pullin import (
    VARIANTS,
    _one,
    contact_counts,
    margins_table,
    parse_margins,
    pullin_table,
)


def test_margins_parse_peak_and_last_block_factors():
    assert parse_margins('0.8/1.2') == (0.8, 1.2)
    assert parse_margins('0/0') == (0.0, 0.0)


@pytest.mark.parametrize('text', ['0.8', '0.8/1.2/3', 'a/b', '-1/1', 'nan/1', '0.5/11'])
def test_bad_margins_name_the_text(text):
    with pytest.raises(ValueError, match=f'margins {text!r}'):
        parse_margins(text)


def test_margins_table_counts_and_names_the_longest_contact():
    rows = [
        {
            'deviation_margin': 0.3,
            'deviation_fast_margin': 0.5,
            'idle_firing_db': 30.7,
            'cases': 35,
            'cases_with_contact': 2,
            'contact_ms_total': 12.5,
            'worst_case': '700 rpm, load 0.4, seed 1',
            'worst_contact_ms': 10.0,
        },
        {
            'deviation_margin': 0.8,
            'deviation_fast_margin': 1.2,
            'idle_firing_db': 20.4,
            'cases': 35,
            'cases_with_contact': 0,
            'contact_ms_total': 0.0,
            'worst_case': '',
            'worst_contact_ms': 0.0,
        },
    ]
    lines = margins_table(rows).splitlines()
    assert len(lines) == 4
    assert '| 0.3 / 0.5 | 30.7 | 2 of 35 | 12.5 | 10.0 ms (700 rpm, load 0.4, seed 1) |' in lines
    assert lines[3].endswith('| 0 of 35 | 0.0 | - |')


def _r(ms, db=10.0):
    return {'end_stop_steps': round(ms / 5e-3), 'contact_ms': ms, 'firing_db': db}


def test_pullin_table_puts_the_flux_drive_first_beside_shaped():
    assert VARIANTS[0] == 'flux'
    res = {
        'idle D 750 rpm': {
            'flux': _r(0.0, 38.2),
            'sensed': _r(0.0, 19.8),
            'fixed_limit': _r(0.0, 20.2),
        },
        '700 rpm, load 0.8, seed 2': {
            'flux': _r(0.0, 3.1),
            'sensed': _r(1.3, 2.0),
            'fixed_limit': _r(2500.0, -4.0),
        },
        '800 rpm, load 0.4, seed 1': {
            'flux': _r(0.25, 9.0),
            'sensed': _r(0.0, 6.5),
            'fixed_limit': _r(2200.0, -1.8),
        },
    }
    lines = pullin_table(res).splitlines()
    assert lines[0].startswith(
        '| case | flux (default): contact [ms] / firing order [dB] | shaped, runner sensing:'
    )
    assert '| idle D 750 rpm | 0.00 / 38.2 | 0.00 / 19.8 | 0.00 / 20.2 |' in lines
    assert lines[-1] == '| cases with contact | 1 of 3 | 1 of 3 | 2 of 3 |'
    k = contact_counts(res)
    assert k['flux'] == {
        'cases': 3,
        'cases_with_contact': 1,
        'longest_contact_ms': 0.25,
        'longest_case': '800 rpm, load 0.4, seed 1',
    }
    assert k['fixed_limit']['longest_contact_ms'] == 2500.0


def test_a_pullin_file_without_flux_runs_still_tabulates():
    res = {'idle D 750 rpm': {'sensed': _r(0.0), 'fixed_limit': _r(0.0)}}
    assert 'flux' not in contact_counts(res)
    lines = pullin_table(res).splitlines()
    assert 'flux' not in lines[0] and lines[-1] == '| cases with contact | 0 of 1 | 0 of 1 |'


def test_an_unknown_variant_is_refused_before_running():
    with pytest.raises(ValueError, match="variant 'current'"):
        _one(('idle D 750 rpm', {}, 'current'))
