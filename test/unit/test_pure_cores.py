"""The pure cores (acm_model and every package's core/) import and run without rclpy."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

TOP = Path(__file__).resolve().parents[2]

BLOCK_ROS = r"""
import importlib, importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'acm_msgs'):
            raise ImportError(f'{name} must not be imported by a pure core')
        return None
sys.meta_path.insert(0, Block())
for mod in sys.argv[1:]:
    importlib.import_module(mod)
print('imported', len(sys.argv) - 1)
"""


def _core_modules() -> list[str]:
    mods = []
    model = TOP / 'src' / 'acm_model' / 'acm_model'
    mods += [f'acm_model.{p.stem}' for p in sorted(model.glob('*.py')) if p.stem != '__init__']
    for core in sorted(TOP.glob('src/*/*/core')):
        pkg = core.parent.name
        mods.append(f'{pkg}.core')
        mods += [f'{pkg}.core.{p.stem}' for p in sorted(core.glob('*.py')) if p.stem != '__init__']
    return mods


def test_pure_cores_import_without_rclpy():
    mods = _core_modules()
    assert 'acm_model.mount' in mods and 'acm_model.actuator' in mods
    r = subprocess.run(
        [sys.executable, '-c', BLOCK_ROS, 'acm_model', *mods],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert f'imported {len(mods) + 1}' in r.stdout


def test_no_ros_import_in_acm_model_sources():
    for path in (TOP / 'src' / 'acm_model').rglob('*.py'):
        text = path.read_text()
        assert 'import rclpy' not in text and 'from rclpy' not in text, path
