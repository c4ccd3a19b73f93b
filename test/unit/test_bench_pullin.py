"""acm-bench pullin --margins: argument parsing and the trade-off table (pure parts)."""

from __future__ import annotations

import pytest

from acm_tools.bench_pullin import margins_table, parse_margins


def test_margins_parse_peak_and_last_block_factors():
    assert parse_margins('0.8/1.2') == (0.8, 1.2)
    assert parse_margins('0/0') == (0.0, 0.0)


@pytest.mark.parametrize('text', ['0.8', '0.8/1.2/3', 'a/b', '-1/1', 'nan/1', '0.5/11'])
def test_bad_margins_name_the_text(text):
    with pytest.raises(ValueError, match=f'margins {text!r}'):
        parse_margins(text)


def test_margins_table_counts_and_names_the_longest_contact():
    rows = [{'deviation_margin': 0.3, 'deviation_fast_margin': 0.5, 'idle_firing_db': 30.7,
             'cases': 35, 'cases_with_contact': 2, 'contact_ms_total': 12.5,
             'worst_case': '700 rpm, load 0.4, seed 1', 'worst_contact_ms': 10.0},
            {'deviation_margin': 0.8, 'deviation_fast_margin': 1.2, 'idle_firing_db': 20.4,
             'cases': 35, 'cases_with_contact': 0, 'contact_ms_total': 0.0,
             'worst_case': '', 'worst_contact_ms': 0.0}]
    lines = margins_table(rows).splitlines()
    assert len(lines) == 4
    assert '| 0.3 / 0.5 | 30.7 | 2 of 35 | 12.5 | 10.0 ms (700 rpm, load 0.4, seed 1) |' in lines
    assert lines[3].endswith('| 0 of 35 | 0.0 | - |')
