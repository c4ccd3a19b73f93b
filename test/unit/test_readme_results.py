"""The README's results section is generated (acm_tools.readme_results)."""

from __future__ import annotations

from pathlib import Path

import pytest

from acm_tools.readme_results import BEGIN, END, ReadmeError, splice, update_readme

TOP = Path(__file__).resolve().parents[2]


def test_splice_replaces_only_the_marked_section():
    text = f'# T\n\nbefore\n{BEGIN} (generated) -->\nold 1\nold 2\n{END}\nafter\n'
    out = splice(text, '| a | b |\n|---|---|\n| 1 | 2 |\n')
    assert out == (
        f'# T\n\nbefore\n{BEGIN} (generated) -->\n| a | b |\n|---|---|\n| 1 | 2 |\n{END}\nafter\n'
    )
    assert splice(out, 'x') == f'# T\n\nbefore\n{BEGIN} (generated) -->\nx\n{END}\nafter\n'


@pytest.mark.parametrize(
    'text', ['no markers\n', f'{END}\n{BEGIN} -->\n', f'{BEGIN} -->\n{BEGIN} -->\n{END}\n']
)
def test_a_readme_without_one_pair_of_markers_is_refused(text):
    with pytest.raises(ReadmeError, match='expected one'):
        splice(text, 'x')


def test_update_needs_the_summary_table(tmp_path):
    readme = tmp_path / 'README.md'
    readme.write_text(f'{BEGIN} -->\n{END}\n')
    with pytest.raises(ReadmeError, match=r'summary_readme\.md: not found'):
        update_readme(readme, tmp_path)
    (tmp_path / 'summary_readme.md').write_text('| idle | 35 dB |\n')
    update_readme(readme, tmp_path)
    assert '| idle | 35 dB |' in readme.read_text()


def test_the_project_readme_has_the_results_markers():
    splice((TOP / 'README.md').read_text(), 'x')  # raises without exactly one pair


def test_the_readme_is_a_users_page_of_at_most_12_kb():
    # Results history, studies and design notes go to docs/ (issue #17).
    size = len((TOP / 'README.md').read_bytes())
    assert size <= 12_000, f'README.md has {size} bytes'
