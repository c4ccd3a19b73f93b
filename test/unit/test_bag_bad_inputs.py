"""Every bag tool refuses bad input with one line on stderr naming it, and exit code 2."""

from __future__ import annotations

import subprocess

import pytest

from acm_bag import record_node, replay_node
from acm_tools import report
from helpers.bags import BAD_INPUTS, make_bad, make_bag
from helpers.procs import node_argv


@pytest.fixture(scope='module')
def bad(tmp_path_factory):
    root = tmp_path_factory.mktemp('bad')
    good = make_bag(root / 'good', duration_s=3.0, on_at_s=1.5)
    return {kind: make_bad(kind, root / kind, good) for kind in BAD_INPUTS}


def _one_line(capsys, prog: str, *needles: str) -> str:
    err = capsys.readouterr().err.strip()
    assert 'Traceback' not in err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f'{prog}: ')
    for n in needles:
        assert n in err, err
    return err


REPLAY_EXTRA = {'unknown_type': ['--topics', '/lab/transmitted_force', '--block-s', '0.01']}
WHY = {
    'missing': 'no such file or directory',
    'not_a_bag': 'not a rosbag2 bag',
    'sqlite3': 'sqlite3',
    'truncated': 'truncated or damaged',
    'corrupt': 'damaged data',
    'garbage_mcap': 'truncated or damaged',
}


@pytest.mark.slow
@pytest.mark.parametrize('kind', BAD_INPUTS)
def test_replay_refuses(kind, bad, capsys, ros_domain, monkeypatch):
    # Every bad bag is refused before rclpy starts, so nothing of it reaches the graph
    # (a damaged chunk too: replay reads the whole bag once before its first message).
    import rclpy

    def _no_start(*_args, **_kw):
        raise AssertionError('replay started ROS with a bad bag')

    monkeypatch.setattr(rclpy, 'init', _no_start)
    path = bad[kind]
    rc = replay_node.main(
        ['replay', str(path), '--wall', '--rate', '100', *REPLAY_EXTRA.get(kind, [])]
    )
    assert rc == 2
    why = {
        'no_topics': 'none of the vehicle-bag topics',
        'unknown_type': 'foo_msgs/msg/Signal',
    }.get(kind, WHY.get(kind, ''))
    _one_line(capsys, 'replay', path.name, why)


@pytest.mark.parametrize('kind', BAD_INPUTS)
def test_report_refuses_and_writes_nothing(kind, bad, capsys, tmp_path):
    out = tmp_path / 'out'
    assert report.main(['acm-report', str(bad[kind]), '--out', str(out)]) == 2
    why = {
        'no_topics': 'no /lab/transmitted_force',
        'unknown_type': 'has type foo_msgs/msg/Signal',
    }.get(kind, WHY.get(kind, ''))
    _one_line(capsys, 'acm-report', bad[kind].name, why)
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('kind', ['missing', 'not_a_bag', 'sqlite3', 'garbage_mcap'])
def test_repair_refuses(kind, bad, capsys):
    assert record_node.repair_main(['bag-repair', str(bad[kind])]) == 2
    why = {'not_a_bag': 'no .mcap file', 'garbage_mcap': 'not an MCAP file'}.get(
        kind, WHY.get(kind, '')
    )
    _one_line(capsys, 'bag-repair', bad[kind].name, why)


@pytest.mark.slow
def test_repair_mends_what_it_can(bad, capsys, tmp_path):
    import shutil

    for kind in ('truncated', 'corrupt'):
        bag = tmp_path / kind
        shutil.copytree(bad[kind], bag)
        assert record_node.main(['record', '--repair', str(bag)]) == 0
        assert 'recovered' in capsys.readouterr().out
        assert report.main(['acm-report', str(bag), '--out', str(tmp_path / f'{kind}_rep')]) == 0
    assert record_node.repair_main(['bag-repair', str(bad['no_topics'])]) == 0
    assert 'nothing to repair' in capsys.readouterr().out


def test_record_refuses_an_existing_output_and_bad_arguments(tmp_path, capsys):
    assert record_node.main(['record', str(tmp_path)]) == 2
    _one_line(capsys, 'record', str(tmp_path), 'exists already')
    assert record_node.main(['record']) == 2
    _one_line(capsys, 'record', 'no output bag directory')
    assert record_node.main(['record', str(tmp_path / 'new'), '--regex', '(']) == 2
    _one_line(capsys, 'record', 'not a regular expression')
    assert not (tmp_path / 'new').exists()


def test_replay_refuses_bad_arguments(bad, capsys):
    good = bad['truncated'].parent.parent / 'good'
    assert replay_node.main(['replay', str(good), '--remap', 'x:=y']) == 2
    _one_line(capsys, 'replay', "--remap 'x:=y'")
    assert replay_node.main(['replay', str(good), '--topics', '/clock']) == 2
    _one_line(capsys, 'replay', '/clock cannot be replayed')
    assert replay_node.main(['replay', str(good), '--rate', '0']) == 2
    _one_line(capsys, 'replay', '--rate 0')


@pytest.mark.parametrize('exe', ['record', 'replay', 'acm-report', 'bag-repair'])
def test_the_installed_tools_exit_2_on_a_missing_bag(exe, tmp_path):
    target = tmp_path / 'nothing_here'
    args = ['--repair', str(target)] if exe == 'record' else [str(target)]
    package = 'acm_tools' if exe == 'acm-report' else 'acm_bag'
    proc = subprocess.run(
        [*node_argv(package, exe), *args],
        capture_output=True,
        text=True,
        timeout=60,
        stdin=subprocess.DEVNULL,
        check=False,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip() == f'{exe}: {target}: no such file or directory'
