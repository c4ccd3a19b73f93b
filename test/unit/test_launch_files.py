"""The installed launch files check out against the installed workspace, and a wrong one fails.

``launch`` is not on PyPI, so the files are read by ``acm_tools.launch_files`` (the subset of
the launch XML they use); every executable, parameter file and argument they name is looked
up in ``install/`` as ``ros2 launch`` would. Whether each parameter is one the node declares,
with a value it takes, is checked by starting the nodes (test_launch_graph.py).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from acm_tools.launch_files import LaunchFileError, Workspace, check, find_launch_file

TOP = Path(__file__).resolve().parents[2]
WS = Workspace(tuple(sorted(p for p in (TOP / 'install').iterdir() if p.is_dir())))
IDLE = 'idle_closed_loop.launch.xml'
REPLAY = 'vehicle_bag_replay.launch.xml'
PLAYER = 'bag_play_graph.launch.xml'


def _installed(name: str) -> Path:
    return find_launch_file('acm_bringup', name, WS)


def test_the_idle_launch_starts_the_graph_with_engine_sim_waiting_for_the_others():
    nodes = check(_installed(IDLE), {}, WS)
    by = {n.name: n for n in nodes}
    assert list(by) == ['record', 'mount_sim', 'estimator', 'controller', 'engine_sim']
    assert [n.name for n in nodes if n.shutdown_on_exit] == ['engine_sim']
    assert by['engine_sim'].inline()['participants'] == [
        'record',
        'mount_sim',
        'estimator',
        'controller',
    ]
    assert by['record'].args == ['out/launch/idle_closed_loop', '--all', '--sync']
    for n in ('mount_sim', 'estimator', 'controller', 'engine_sim'):
        files = [p for p in by[n].parameters if isinstance(p, Path)]
        assert [f.name for f in files] == [f'{n}.yaml'], n  # its installed file, first


def test_one_supply_voltage_reaches_the_plant_and_the_controller():
    nodes = {n.name: n for n in check(_installed(IDLE), {'supply_voltage_v': '24.0'}, WS)}
    assert nodes['mount_sim'].inline()['supply_voltage_v'] == 24.0
    assert nodes['controller'].inline()['supply_voltage_v'] == 24.0
    replay = {
        n.name: n for n in check(_installed(REPLAY), {'bag': 'b', 'supply_voltage_v': '12'}, WS)
    }
    assert replay['mount_sim'].inline()['supply_voltage_v'] == 12
    assert replay['controller'].inline()['supply_voltage_v'] == 12


def test_the_replay_launch_needs_a_bag_and_names_its_participants():
    with pytest.raises(LaunchFileError, match=r"argument 'bag' is required"):
        check(_installed(REPLAY), {}, WS)
    nodes = {n.name: n for n in check(_installed(REPLAY), {'bag': 'bags/vehicle_idle_d'}, WS)}
    assert nodes['replay'].args == [
        'bags/vehicle_idle_d',
        '--participants',
        'record',
        'mount_sim',
        'estimator',
        'controller',
    ]
    assert [n for n, v in nodes.items() if v.shutdown_on_exit] == ['replay']


def test_the_player_launch_runs_every_acm_node_off_the_block_protocol_on_the_bags_time():
    nodes = {n.name: n for n in check(_installed(PLAYER), {'mode': 'shaped'}, WS)}
    assert list(nodes) == ['record', 'mount_sim', 'estimator', 'controller']
    assert not any(n.shutdown_on_exit for n in nodes.values())  # the player is outside
    assert '--sync' not in nodes['record'].args  # nobody waits for a block report
    for n in ('mount_sim', 'estimator', 'controller'):
        inline = nodes[n].inline()
        assert inline['sync_blocks'] is False, n
        assert inline['use_sim_time'] is True, n
    assert nodes['controller'].inline()['mode'] == 'shaped'


def test_an_argument_the_file_does_not_declare_is_refused():
    with pytest.raises(LaunchFileError, match=r"no argument 'supply_v' \(arguments: bag, "):
        check(_installed(IDLE), {'supply_v': '24'}, WS)


MUTATIONS = [
    ('exec="controller"', 'exec="controler"', r"acm_controller has no executable 'controler'"),
    ('pkg="acm_estimator"', 'pkg="acm_estimater"', r"package 'acm_estimater' is not installed"),
    (
        'config/estimator.yaml',
        'config/estimater.yaml',
        r'parameter file .*estimater\.yaml does not',
    ),
    ('$(var mode)', '$(var drive)', r'\$\(var drive\) names no declared <arg>'),
    ('output="screen">', 'output="screen" respawn="true">', r"unknown attribute 'respawn'"),
    ("'record', 'mount_sim'", "'recorder', 'mount_sim'", r"waits for participant 'recorder'"),
    (
        '$(find-pkg-share acm_estimator)',
        '$(find-pkg-prefix acm_estimator)',
        r'substitution \$\(find-pkg-prefix acm_estimator\) is not one',
    ),
    ('on_exit="shutdown"', '', r'0 nodes end the launch .*expected the time source, engine_sim'),
    (
        'name="record" args',
        'name="record" on_exit="shutdown" args',
        r'2 nodes end the launch \(on_exit="shutdown": record, engine_sim\)',
    ),
    ('name="estimator" output', 'name="mount_sim" output', r"two nodes named '/mount_sim'"),
    (
        '<param name="mode" value="$(var mode)"/>',
        '<param name="mode"/>',
        r'expected name and value',
    ),
    ('</launch>', '<timer period="1.0"/></launch>', r'<timer> is not an element'),
]


@pytest.mark.parametrize(
    ('old', 'new', 'message'), MUTATIONS, ids=[m[1] or m[0] for m in MUTATIONS]
)
def test_a_wrong_launch_file_is_refused_with_one_line_naming_it(tmp_path, old, new, message):
    text = _installed(IDLE).read_text()
    assert old in text
    bad = tmp_path / IDLE
    bad.write_text(text.replace(old, new, 1))
    with pytest.raises(LaunchFileError, match=message) as err:
        check(bad, {}, WS)
    assert '\n' not in str(err.value)
    assert str(err.value).startswith(str(bad))


def test_the_two_mount_launch_puts_each_acm_under_its_namespace_with_one_rear_ratio():
    nodes = check(_installed('two_mounts.launch.xml'), {'rear_lever_ratio': '-0.8'}, WS)
    by = {n.full_name: n for n in nodes}
    assert sorted(by) == sorted(
        ['/record', '/engine_sim']
        + [
            f'/{m}/{n}'
            for m in ('front', 'rear')
            for n in ('mount_sim', 'estimator', 'controller')
        ]
    )
    assert '-r' in by['/rear/controller'].ros_args(lambda b: Path('x'))
    assert '__ns:=/rear' in by['/rear/controller'].ros_args(lambda b: Path('x'))
    engine = by['/engine_sim'].inline()
    assert engine['mount_namespaces'] == ['/front', '/rear']
    assert engine['mount_displacement_ratios'] == [1.0, -0.8]
    assert by['/rear/estimator'].inline()['gain_map_scale'] == -0.8
    assert 'gain_map_scale' not in by['/front/estimator'].inline()
    assert len(engine['participants']) == 7


def test_a_participant_outside_the_two_mount_namespaces_is_refused(tmp_path):
    text = _installed('two_mounts.launch.xml').read_text()
    bad = tmp_path / 'two_mounts.launch.xml'
    bad.write_text(text.replace("'rear/estimator'", "'rear/estimater'"))
    with pytest.raises(LaunchFileError, match=r"waits for participant 'rear/estimater'"):
        check(bad, {}, WS)


def test_the_exciter_launch_runs_the_rig_as_the_time_source_and_switches_at_its_sweep():
    from acm_plant_sim.core.exciter import ExciterProgram, ExciterSettings

    nodes = {n.name: n for n in check(_installed('exciter.launch.xml'), {}, WS)}
    assert list(nodes) == ['record', 'mount_sim', 'controller', 'exciter_sim']  # no estimator
    assert [n for n, v in nodes.items() if v.shutdown_on_exit] == ['exciter_sim']
    # The ACM goes on where the rig's second sweep begins (exciter_sim.yaml's program).
    sweep_s = ExciterProgram(ExciterSettings()).sweep_s
    assert nodes['controller'].inline()['enable_at_s'] == sweep_s
    given = {'dwell_s': '1.0', 'enable_at_s': '9.0', 'amplitude_m': '0.00005'}
    nodes = {n.name: n for n in check(_installed('exciter.launch.xml'), given, WS)}
    assert nodes['exciter_sim'].inline()['dwell_s'] == 1.0
    assert nodes['exciter_sim'].inline()['amplitude_m'] == 0.00005
    assert nodes['controller'].inline()['enable_at_s'] == 9.0
