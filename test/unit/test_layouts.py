"""The shipped viewer layouts name the graph's topics and fields, and a wrong name is caught.

The recorded closed-loop run (test_launch_graph.py) checks the layouts against a bag of
every topic; here the checker itself is tried on the committed closed-loop bag.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from acm_bag.replay import BagSource
from acm_bag.typestore import project_typestore
from helpers.layouts import (
    FOXGLOVE,
    PLOTJUGGLER,
    foxglove_problems,
    layout_problems,
    plotjuggler_problems,
)

BAG = Path(__file__).resolve().parents[2] / 'bags' / 'closed_loop_idle'


@pytest.fixture(scope='module')
def bag():
    with BagSource(BAG) as src:
        topics = {t: v.msgtype for t, v in src.topics.items()}
        # The committed bag leaves out the coil commands (their size); the graph has them.
        topics['/acm/coil_command'] = 'acm_msgs/msg/CoilCommand'
        yield topics, {**project_typestore().fielddefs, **src.typestore.fielddefs}


def test_the_shipped_layouts_resolve_on_the_closed_loop_bag(bag):
    assert layout_problems(*bag) == []


def test_the_layouts_are_installed_with_the_bringup_package():
    share = Path(__file__).resolve().parents[2] / 'install' / 'acm_bringup' / 'share'
    for f in (FOXGLOVE, PLOTJUGGLER):
        assert (share / 'acm_bringup' / 'layouts' / f.name).read_text() == f.read_text()


@pytest.mark.parametrize(
    ('old', 'new', 'problem'),
    [
        ('/acm/harmonic.amplitude_n[0]', '/acm/harmonics.amplitude_n[0]', 'topic not in the bag'),
        ('/acm/harmonic.amplitude_n[0]', '/acm/harmonic.amplitude[0]', "has no field 'amplitude'"),
        ('/acm/harmonic.engine_speed_rpm', '/acm/harmonic.engine_speed_rpm[0]', 'not an array'),
        ('acm_levels.force_rms_n', 'acm_levels.force_rms', "not an output of the layout's script"),
        ('event.message.data', 'event.message.samples', 'none of its inputs has it'),
        ('"/acm/coil_sense"]', '"/acm/coil_sensed"]', 'script input /acm/coil_sensed'),
    ],
)
def test_a_wrong_foxglove_path_is_named(bag, old, new, problem):
    def mutated(x):  # every string of the layout, the script's source among them
        if isinstance(x, dict):
            return {k: mutated(v) for k, v in x.items()}
        if isinstance(x, list):
            return [mutated(v) for v in x]
        return x.replace(old, new) if isinstance(x, str) else x

    layout = json.loads(FOXGLOVE.read_text())
    assert mutated(layout) != layout
    problems = foxglove_problems(*bag, mutated(layout))
    assert len(problems) >= 1 and problem in problems[0], problems


@pytest.mark.parametrize(
    ('old', 'new', 'problem'),
    [
        ('/acm/harmonic/quality[0]', '/acm/harmonic/qualities[0]', "has no field 'qualities'"),
        ('/acm/harmonic/quality[0]', '/acm/estimate/quality[0]', 'no topic of the bag'),
    ],
)
def test_a_wrong_plotjuggler_curve_is_named(bag, old, new, problem):
    text = PLOTJUGGLER.read_text()
    assert old in text
    problems = plotjuggler_problems(*bag, ET.fromstring(text.replace(old, new, 1).encode()))
    assert len(problems) == 1 and problem in problems[0], problems
