"""The examples in the docstrings of the ROS-free modules run and print what they say.

Every module of ``acm_model``, of the node packages' ``core`` subpackages and
of ``acm_tools`` whose text holds a ``>>>`` example is collected here, so an
example that goes stale fails the suite.
"""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / 'src'


def _modules_with_examples() -> list[str]:
    names = []
    for path in sorted(SRC.glob('*/*/**/*.py')):
        rel = path.relative_to(SRC)
        pkg_dir, parts = rel.parts[0], rel.with_suffix('').parts[1:]
        pure = pkg_dir in ('acm_model', 'acm_tools') or 'core' in parts
        if not pure or parts[-1].startswith('_aot') or '>>>' not in path.read_text():
            continue
        names.append('.'.join(parts[:-1] if parts[-1] == '__init__' else parts))
    return names


MODULES = _modules_with_examples()


def test_examples_are_found():
    # The collection itself can fail silently (a moved folder): it must see the known ones.
    assert {'acm_model.mount', 'acm_model.amplifier', 'acm_controller.core.controller'} <= set(
        MODULES
    )


@pytest.mark.parametrize('module', MODULES)
def test_docstring_examples(module):
    mod = importlib.import_module(module)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f'{module}: no example ran'
    assert result.failed == 0, f'{module}: {result.failed} of {result.attempted} examples failed'
