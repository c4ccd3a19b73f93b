"""Every package's dependencies are declared, and every declared key resolves with rosdep.

A dependency key in a ``package.xml`` is one of: a package of this workspace, a ROS 2 Jazzy
package, a key of ros/rosdistro's ``rosdep/python.yaml`` that resolves on Ubuntu 24.04
(Jazzy's platform), or a key of the workspace's own rosdep source ``tools/rosdep.yaml``
(docs/setup.md, "rosdep"), each of whose rules installs a package that
``tools/requirements.in`` names. And each third-party module a package's sources import is
one its ``package.xml`` declares (the workspace's own packages: ``test_layers.py``).
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from importlib import metadata
from pathlib import Path

import pytest
import yaml

TOP = Path(__file__).resolve().parents[2]
SRC = TOP / 'src'
ROSDEP = TOP / 'tools' / 'rosdep.yaml'
REQUIREMENTS = TOP / 'tools' / 'requirements.in'

#: The rosdistro keys the packages use, with their Ubuntu rule as ros/rosdistro's
#: ``rosdep/python.yaml`` has it (at 000730dc5f916eb05b15d3f183bd1c17bf1b4722): the apt
#: packages on Ubuntu 24.04, or None where the key has no rule for it (``python3-numba``:
#: bionic and focal only; ``python3-mcap`` and ``python3-rosbags`` are no keys at all).
ROSDISTRO_KEYS: dict[str, list[str] | None] = {
    'python3-numpy': ['python3-numpy'],
    'python3-scipy': ['python3-scipy'],
    'python3-yaml': ['python3-yaml'],
    'python3-ruamel.yaml': ['python3-ruamel.yaml'],
    'python3-matplotlib': ['python3-matplotlib'],
    'python3-psutil': ['python3-psutil'],
    'python3-pytest': ['python3-pytest'],
    'python3-numba': None,
}

#: ROS 2 Jazzy packages the workspace depends on. rosdep takes them from the ROS
#: distribution; here they come from PyPI wheels (tools/requirements.in), all but these:
ROS_PACKAGES = {
    'rclpy',
    'std_msgs',
    'sensor_msgs',
    'diagnostic_msgs',
    'rosgraph_msgs',
    'std_srvs',
    'builtin_interfaces',
    'rcl_interfaces',
    'ament_index_python',
    'domain_coordinator',
    'ament_cmake',
    'rosidl_default_generators',
    'rosidl_default_runtime',
    'launch',
    'launch_ros',
    'launch_xml',
}
NOT_ON_PYPI = {'launch', 'launch_ros', 'launch_xml'}

#: The key a third-party import needs (a ROS package's import name is its package name).
IMPORT_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'ruamel': 'python3-ruamel.yaml',
    'matplotlib': 'python3-matplotlib',
    'psutil': 'python3-psutil',
    'mcap': 'python3-mcap-pip',
    'rosbags': 'python3-rosbags-pip',
    'numba': 'python3-numba-pip',
    'pytest': 'python3-pytest',
}

DEPEND_TAGS = (
    'depend',
    'exec_depend',
    'build_depend',
    'build_export_depend',
    'buildtool_depend',
    'test_depend',
)


def _packages() -> list[Path]:
    return sorted(p for p in SRC.iterdir() if (p / 'package.xml').exists())


def _declared(package: Path) -> set[str]:
    root = ET.parse(package / 'package.xml').getroot()
    return {e.text.strip() for tag in DEPEND_TAGS for e in root.iter(tag) if e.text}


def _workspace() -> set[str]:
    return {p.name for p in _packages()}


def _own_rules() -> dict:
    return yaml.safe_load(ROSDEP.read_text()) or {}


def _requirements() -> set[str]:
    names = set()
    for line in REQUIREMENTS.read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            names.add(line.lower().replace('_', '-'))
    return names


def _third_party_imports(package: Path) -> dict[str, str]:
    """Top-level modules the package's sources import (not the standard library, not the
    workspace's own), each with one file that does."""
    found: dict[str, str] = {}
    skip = set(sys.stdlib_module_names) | _workspace() | {'setuptools'}
    for f in sorted(package.rglob('*.py')):
        if f.name == 'setup.py':
            continue
        tree = ast.parse(f.read_text(), filename=str(f))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top not in skip:
                    found.setdefault(top, str(f.relative_to(TOP)))
    return found


@pytest.mark.parametrize('package', _packages(), ids=lambda p: p.name)
def test_every_declared_key_resolves(package):
    own = _own_rules()
    problems = []
    for key in sorted(_declared(package)):
        if key in _workspace() or key in own:
            continue
        if key in ROS_PACKAGES:
            continue
        if key in ROSDISTRO_KEYS:
            if ROSDISTRO_KEYS[key] is None:
                problems.append(f'{key}: rosdistro has no rule for Ubuntu 24.04')
            continue
        problems.append(f'{key}: neither a workspace or ROS package nor a rosdep key')
    assert not problems, f'{package.name}/package.xml: ' + '; '.join(problems)


@pytest.mark.parametrize('package', _packages(), ids=lambda p: p.name)
def test_every_third_party_import_is_declared(package):
    declared = _declared(package)
    missing = []
    for module, where in sorted(_third_party_imports(package).items()):
        key = IMPORT_KEYS.get(module, module)
        if key not in IMPORT_KEYS.values() and key not in ROS_PACKAGES:
            missing.append(f'{module} ({where}): no rosdep key known for it')
        elif key not in declared:
            missing.append(f'{module} ({where}) needs {key}')
    assert not missing, f'{package.name}/package.xml: ' + '; '.join(missing)


def test_the_workspace_rosdep_rules_install_what_the_setup_installs():
    own = _own_rules()
    wanted = _requirements()
    used = set().union(*(_declared(p) for p in _packages()))
    assert own, 'tools/rosdep.yaml has no rules'
    for key, rules in own.items():
        assert key in used, f'tools/rosdep.yaml: {key} is used by no package.xml'
        assert key not in ROSDISTRO_KEYS or ROSDISTRO_KEYS[key] is None, (
            f'tools/rosdep.yaml: {key} shadows a rosdistro key'
        )
        for platform in ('ubuntu', 'debian'):
            packages = rules[platform]['pip']['packages']
            for name in packages:
                assert name.lower().replace('_', '-') in wanted, (
                    f'tools/rosdep.yaml: {key} installs {name}, which tools/requirements.in '
                    'does not name'
                )


@pytest.mark.skipif(
    Path(sys.prefix).resolve() != (TOP / '.venv').resolve(),
    reason="not the workspace's .venv: the ROS packages come from a system install",
)
def test_the_ros_packages_are_installed_here():
    # Where PyPI has the ROS package, the workspace installs it from there: a Python
    # package to import, or a CMake one's wheel.
    from importlib.util import find_spec

    for name in sorted(ROS_PACKAGES - NOT_ON_PYPI):
        if find_spec(name) is None:
            wheel = 'ros-jazzy-' + name.replace('_', '-')
            assert metadata.distribution(wheel).metadata['Name'], name
