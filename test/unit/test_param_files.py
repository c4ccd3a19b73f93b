"""The generated parameter files of estimator, mount_sim and exciter_sim match their settings
classes."""

from __future__ import annotations

import dataclasses

import pytest
import yaml

from acm_model.settings import settings_from_mapping
from acm_tools import param_files


def test_generated_parameter_files_are_up_to_date(capsys):
    assert param_files.main(['--check']) == 0, capsys.readouterr().err


@pytest.mark.parametrize('path', list(param_files.FILES), ids=lambda p: p.name)
def test_parameter_file_lists_every_setting_with_its_default_and_loads(path):
    node = path.stem
    params = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    text = path.read_text()
    module, sections = {
        'estimator': ('acm_estimator', 3),
        'mount_sim': ('acm_plant_sim', 3),
        'exciter_sim': ('acm_plant_sim', 2),
    }[node]
    classes = [c for c in _classes(text) if c.__module__.startswith((module, 'acm_graph'))]
    assert len(classes) == sections
    for cls in classes:
        fields = {f.name: f.default for f in dataclasses.fields(cls)}
        present = {k: v for k, v in fields.items() if v != ()}
        got = {k: tuple(params[k]) if isinstance(params[k], list) else params[k] for k in present}
        assert got == present, cls.__name__
        settings_from_mapping(cls, got, str(path))  # every value passes the class's checks
    for line in text.splitlines():
        if line.startswith('    ') and ':' in line and not line.lstrip().startswith('#'):
            assert '  # ' in line, line  # each parameter carries its comment


def test_a_changed_default_makes_the_check_fail(tmp_path, monkeypatch, capsys):
    path, make = next(iter(param_files.FILES.items()))
    stale = tmp_path / path.name
    stale.write_text(make().replace('teeth_per_rev: 60', 'teeth_per_rev: 36'))
    monkeypatch.setattr(param_files, 'FILES', {stale: make})
    assert param_files.main(['--check']) == 1
    assert 'out of date' in capsys.readouterr().err


def _classes(text: str):
    import importlib

    for line in text.splitlines():
        if line.strip().startswith('# -- ') and '(' in line:
            dotted = line.rsplit('(', 1)[1].rstrip(' -)')
            mod, _, name = dotted.rpartition('.')
            yield getattr(importlib.import_module(mod), name)
