"""acm-bench profile: a node's profile split into kinds of work."""

from __future__ import annotations

import pytest

from acm_tools.bench.profile import KINDS, split_profile

CORE = '/w/src/acm_controller/acm_controller/core/force.py'
NODE = '/w/src/acm_controller/acm_controller/node.py'
NUMPY = '/venv/lib/python3.11/site-packages/numpy/core/fromnumeric.py'
MSG = '/w/build/acm_msgs/acm_msgs/msg/_coil_command.py'
PUBLISH = "<method 'publish' of 'rclpy._rclpy_pybind11.Publisher' objects>"


class _Stats:
    """What split_profile reads of a pstats.Stats: (file, line, function) -> (cc, nc, tt,
    ct, callers), callers (file, line, function) -> (cc, nc, tt, ct)."""

    def __init__(self) -> None:
        self.stats = {
            (CORE, 10, 'harmonic_sum'): (4, 4, 0.30, 0.50, {}),
            (NODE, 20, '_process'): (1, 1, 0.05, 1.0, {}),
            (MSG, 30, '__init__'): (2, 2, 0.02, 0.02, {}),
            ('~', 0, PUBLISH): (2, 2, 0.40, 0.40, {}),
            # numpy's own time goes to its callers, by their share of the calls: 3 of 4 from
            # the core, 1 of 4 from the node.
            (NUMPY, 40, 'sum'): (
                4,
                4,
                0.20,
                0.20,
                {(CORE, 10, 'harmonic_sum'): (3, 3, 0, 0), (NODE, 20, '_process'): (1, 1, 0, 0)},
            ),
        }


def test_own_time_goes_to_the_kind_of_its_code():
    kinds, top = split_profile(_Stats(), top=3)
    assert set(kinds) == set(KINDS)
    assert kinds['cores'] == pytest.approx(0.30 + 0.15)
    assert kinds['node glue'] == pytest.approx(0.05 + 0.05)
    assert kinds['messages'] == pytest.approx(0.02)
    assert kinds['rclpy'] == pytest.approx(0.40)
    assert sum(kinds.values()) == pytest.approx(0.97)  # nothing lost, nothing counted twice
    assert [r['function'] for r in top] == [
        f'~ {PUBLISH}',
        'force.py:10 harmonic_sum',
        'fromnumeric.py:40 sum',
    ]
