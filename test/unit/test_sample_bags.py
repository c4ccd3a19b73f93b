"""acm-sample-bags refuses a folder it cannot write before it starts any node."""

from __future__ import annotations

from acm_tools import sample_bags


def test_an_unwritable_output_is_one_line_and_exit_2(tmp_path, capsys):
    blocker = tmp_path / 'a_file'
    blocker.write_text('x')
    assert sample_bags.main([str(blocker / 'bags')]) == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [
        f'acm-sample-bags: {blocker / "bags"}: cannot write there (Not a directory)'
    ]
