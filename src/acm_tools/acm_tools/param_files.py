"""The nodes' commented parameter files, written from the settings classes.

Every node declares one ROS parameter per field of its settings dataclasses
(:mod:`acm_graph.ros_settings`); the unit, meaning and allowed range of each
field live once, in the field's :func:`acm_model.settings.setting` metadata.
This module writes them out as a ``--params-file`` YAML with one commented
line per parameter, so that the file and the code cannot disagree::

    python -m acm_tools.param_files            # rewrite the files listed in FILES
    python -m acm_tools.param_files --check    # exit 1 if one is out of date

``test/unit/test_param_files.py`` runs the check.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

__all__ = ['FILES', 'main', 'params_yaml']

_SRC = Path(__file__).resolve().parents[2]


def _value(v) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, str):
        return f"'{v}'"
    if isinstance(v, tuple):
        return '[' + ', '.join(_value(x) for x in v) + ']'
    if isinstance(v, float):
        return repr(v)
    return json.dumps(v)


def params_yaml(node: str, sections: Sequence[tuple[str, type]], header: str) -> str:
    """A ``--params-file`` document for ``node`` with every field of ``sections``.

    Parameters
    ----------
    node : str
        Node name (its executable, named in the usage line; the key is ``/**``).
    sections : sequence of (title, settings class)
        Each class's fields, under a comment line with its title.
    header : str
        Comment text put first (one or more lines, without ``#``).
    """
    lines = [f'# {h}'.rstrip() for h in header.strip().splitlines()]
    lines += [
        '#',
        '# Written by `python -m acm_tools.param_files` from the settings classes',
        '# (each line: default  # [unit] meaning (allowed values)). Use with',
        f'#   {node} --ros-args --params-file THIS_FILE',
        '# Keyed /** (any node name): a node renamed with -r __node:=NAME or started under a',
        '# namespace keeps the file; a parameter the node does not declare stops the node.',
        '/**:',
        '  ros__parameters:',
    ]
    for title, cls in sections:
        lines += ['', f'    # -- {title} ({cls.__module__}.{cls.__name__}) --']
        for f in dataclasses.fields(cls):
            info = f.metadata['setting']
            unit = f'[{info.unit}] ' if info.unit else ''
            rng = info.range_text()
            rng = '' if rng == 'any value' else f' ({rng})'
            entry = f'    {f.name}: {_value(f.default)}'
            if f.default == ():
                entry = f'    # {f.name}: []  (empty list: leave unset)'
            lines.append(f'{entry:<44}  # {unit}{info.description}{rng}')
    return '\n'.join(lines) + '\n'


def _estimator() -> str:
    from acm_estimator.core.settings import EstimatorSettings
    from acm_estimator.node import NodeSettings
    from acm_graph.sim_sync import ParticipantSettings

    return params_yaml(
        'estimator',
        [
            ('estimator core: decoding, tooth learning, harmonics, gain map', EstimatorSettings),
            ('node: files and publishing', NodeSettings),
            ('sim-time block protocol participant', ParticipantSettings),
        ],
        'Parameters of the acm_estimator `estimator` node: 60-2 crank decoding with the cam\n'
        'phase, tooth-pitch error learning in fuel cut, firing-order harmonics of the crank\n'
        'speed, and the gain map to the chassis-force harmonic (paper Section 5).',
    )


def _mount_sim() -> str:
    from acm_graph.sim_sync import ParticipantSettings
    from acm_plant_sim.core.mount_plant import MountSettings
    from acm_plant_sim.mount_node import NodeSettings

    return params_yaml(
        'mount_sim',
        [
            ('mount plant: integration, amplifier, carrier, chassis', MountSettings),
            (
                'node: mount and actuator files (Tables 2 and 3), commanders, hardware unit',
                NodeSettings,
            ),
            ('sim-time block protocol participant', ParticipantSettings),
        ],
        'Parameters of the acm_plant_sim `mount_sim` node: the hydraulic mount of acm_model\n'
        '(Tables 2 and 3) with the two-coil Maxwell actuator (Eq. 13, end stops), the PI coil\n'
        'amplifier on the supply, the inductance-sensing carrier and the fail-safe.',
    )


def _exciter_sim() -> str:
    from acm_plant_sim.core.exciter import ExciterSettings
    from acm_plant_sim.time_source_node import TimeSourceSettings

    return params_yaml(
        'exciter_sim',
        [
            ('exciter rig: the stepped sine of the dynamic-stiffness test', ExciterSettings),
            ('time source: blocks, participants, pacing', TimeSourceSettings),
        ],
        "Parameters of the acm_plant_sim `exciter_sim` node: the exciter rig of the paper's\n"
        "Fig. 17 (a stepped sine of the engine-side displacement, the rig's reference on\n"
        "acm/harmonic in place of the estimator) and the graph's time source.",
    )


#: Parameter file -> function producing its text.
FILES = {
    _SRC / 'acm_estimator' / 'config' / 'estimator.yaml': _estimator,
    _SRC / 'acm_plant_sim' / 'config' / 'mount_sim.yaml': _mount_sim,
    _SRC / 'acm_plant_sim' / 'config' / 'exciter_sim.yaml': _exciter_sim,
}


def main(argv: list[str] | None = None) -> int:
    """Write (or ``--check``) the generated parameter files."""
    p = argparse.ArgumentParser(
        prog='python -m acm_tools.param_files', description=__doc__.splitlines()[0]
    )
    p.add_argument('--check', action='store_true', help='only report out-of-date files')
    args = p.parse_args(argv)
    stale = []
    for path, make in FILES.items():
        text = make()
        if args.check:
            if not path.is_file() or path.read_text() != text:
                stale.append(path)
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f'wrote {path}')
    for path in stale:
        print(f'{path}: out of date; run python -m acm_tools.param_files', file=sys.stderr)
    return 1 if stale else 0


if __name__ == '__main__':
    sys.exit(main())
