"""The packages stand in layers: each imports only packages below it, and declares them.

Read from the sources (``ast``), not by importing: every ``import`` and ``from ...
import`` of a project package, at any depth of the module (function-local imports
count), is checked against the layer table of the graph contract and against the
importing package's ``package.xml``.
"""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / 'src'

LAYER = {
    'acm_msgs': 0,
    'acm_model': 0,
    'acm_graph': 1,
    'acm_plant_sim': 2,
    'acm_estimator': 2,
    'acm_controller': 2,
    'acm_bag': 2,
    'acm_tools': 3,
    'acm_bringup': 3,
}
"""Layer of each package (docs/design.md, the graph contract): imports go to a lower layer."""

PURE = {'acm_model'}
"""Packages that must not import ROS (rclpy) at all: the physics everyone shares."""


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name.split('.')[0]) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.lineno, node.module.split('.')[0]))
    return out


def _declared(package: str) -> set[str]:
    root = ET.parse(SRC / package / 'package.xml').getroot()
    tags = ('depend', 'exec_depend', 'build_depend', 'build_export_depend')
    return {e.text.strip() for t in tags for e in root.iter(t) if e.text}


def _python_packages() -> list[str]:
    return sorted(p.name for p in SRC.iterdir() if (p / p.name).is_dir())


def test_every_package_has_a_layer():
    found = {p.name for p in SRC.iterdir() if (p / 'package.xml').exists()}
    assert found == set(LAYER), f'packages without a layer (or gone): {found ^ set(LAYER)}'


@pytest.mark.parametrize('package', _python_packages())
def test_imports_go_down_the_layers_and_are_declared(package):
    declared = _declared(package)
    problems = []
    for path in sorted((SRC / package / package).rglob('*.py')):
        for line, name in _imports(path):
            where = f'{path.relative_to(SRC)}:{line}'
            if name in LAYER and name != package:
                if LAYER[name] >= LAYER[package]:
                    problems.append(
                        f'{where}: {package} (layer {LAYER[package]}) imports '
                        f'{name} (layer {LAYER[name]})'
                    )
                elif name not in declared:
                    problems.append(f'{where}: {package} imports {name}, not in its package.xml')
            if package in PURE and name == 'rclpy':
                problems.append(f'{where}: {package} is the pure physics and imports rclpy')
    assert not problems, '\n'.join(problems)


def test_the_check_sees_an_upward_import(tmp_path):
    bad = tmp_path / 'bad.py'
    bad.write_text('def f():\n    from acm_tools.loop import run_loop\n    return run_loop\n')
    assert (2, 'acm_tools') in _imports(bad)


def test_the_status_codes_are_the_messages():
    import re

    from acm_model.status import EstimateStatus

    text = (SRC / 'acm_msgs' / 'msg' / 'HarmonicEstimate.msg').read_text()
    codes = {
        m.group(1): int(m.group(2))
        for m in re.finditer(r'^uint8 STATUS_(\w+) = (\d+)', text, flags=re.M)
    }
    assert codes == {s.name: s.value for s in EstimateStatus}


MAX_MODULE_LINES = 800
"""No source module longer than this (issue #17): a longer one is split along its seams."""


def test_no_source_module_is_longer_than_the_limit():
    files = [p for p in SRC.glob('*/*/**/*.py') if 'build' not in p.parts]
    assert files, 'no sources found'
    long = {
        str(p.relative_to(SRC)): n
        for p in files
        if (n := len(p.read_text(encoding='utf-8').splitlines())) > MAX_MODULE_LINES
    }
    assert not long, f'modules over {MAX_MODULE_LINES} lines: {long}'


def _colcon_test_paths(package: str) -> list[str]:
    import configparser

    ini = configparser.ConfigParser()
    ini.read(SRC / package / 'pytest.ini', encoding='utf-8')
    return ini['pytest']['testpaths'].split()


def test_colcon_test_runs_every_test_file_in_exactly_one_package():
    top = SRC.parent
    owner: dict[str, list[str]] = {}
    for package in sorted(p.name for p in SRC.iterdir() if (p / 'pytest.ini').is_file()):
        for pattern in _colcon_test_paths(package):
            matched = sorted((SRC / package).glob(pattern))
            assert matched, f'{package}/pytest.ini: {pattern} matches no test file'
            for path in matched:
                owner.setdefault(str(path.resolve().relative_to(top)), []).append(package)
    tests = {str(p.relative_to(top)) for p in (top / 'test').glob('*/test_*.py')}
    assert tests - set(owner) == set(), 'test files that colcon test never runs'
    assert {t: o for t, o in owner.items() if len(o) > 1} == {}, 'test files run twice'


@pytest.mark.parametrize('package', _python_packages())
def test_every_python_package_says_it_has_types_and_installs_the_marker(package):
    # PEP 561: without py.typed, a user's mypy ignores the annotations of an installed package.
    assert (SRC / package / package / 'py.typed').is_file()
    assert 'py.typed' in (SRC / package / 'setup.py').read_text(encoding='utf-8')
