"""Every choice of every node setting can be given as a ROS parameter as it is written.

``-p name:=value`` and the parameter files are read as YAML, where ``off``, ``on``, ``yes``
and ``no`` are booleans: a choice spelt so could not be set (``sensed_coil_planning:=off``
was refused as "must be a string, got False").
"""

from __future__ import annotations

import dataclasses
import importlib

import pytest
import yaml

from acm_model.settings import setting_info

#: The settings classes the nodes declare as parameters (``declare_settings``).
CLASSES = (
    'acm_controller.core.controller_settings.ControllerSettings',
    'acm_controller.core.fxlms.FxlmsSettings',
    'acm_estimator.core.settings.EstimatorSettings',
    'acm_estimator.node.NodeSettings',
    'acm_plant_sim.core.mount_plant.MountSettings',
    'acm_plant_sim.mount_node.NodeSettings',
    'acm_plant_sim.core.engine.EngineSettings',
    'acm_plant_sim.time_source_node.TimeSourceSettings',
    'acm_plant_sim.core.exciter.ExciterSettings',
    'acm_plant_sim.engine_node.MountOutputSettings',
    'acm_graph.sim_sync.ParticipantSettings',
)


def _cls(dotted: str) -> type:
    mod, _, name = dotted.rpartition('.')
    return getattr(importlib.import_module(mod), name)


@pytest.mark.parametrize('dotted', CLASSES, ids=lambda d: d.rsplit('.', 1)[1])
def test_every_choice_reads_back_from_yaml_as_itself(dotted):
    cls = _cls(dotted)
    for name, choice in _choices(cls):
        assert yaml.safe_load(f'{name}: {choice}')[name] == choice, (
            f'{cls.__name__}.{name}: the choice {choice!r} reads as YAML '
            f'{yaml.safe_load(str(choice))!r}'
        )


def test_the_classes_have_choices_to_check():
    assert sum(len(_choices(_cls(d))) for d in CLASSES) >= 10


def _choices(cls: type) -> list[tuple[str, object]]:
    return [
        (f.name, c)
        for f in dataclasses.fields(cls)
        for c in (setting_info(cls, f.name).choices or ())
    ]
