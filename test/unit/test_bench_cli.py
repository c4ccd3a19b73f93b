"""acm-bench's dispatcher: every command module registers its sub-parser and its run, and
the command line stays light (the benchmarks' heavy imports happen when one runs)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from acm_tools.bench import cli, main

NAMES = (
    'plant',
    'profile',
    'core',
    'control',
    'hardware',
    'pullin',
    'orders',
    'latency',
    'realtime',
    'messages',
    'stiffness',
    'thd',
    'summary',
    'readme',
    'estimator',
    'memory',
)


def test_the_help_lists_every_command_in_order(capsys):
    with pytest.raises(SystemExit) as exc:
        main(['--help'])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert '{' + ','.join(NAMES) + '}' in out


@pytest.mark.parametrize('module', cli.COMMANDS, ids=lambda m: m.__name__.rsplit('.', 1)[-1])
def test_each_command_parses_to_the_run_of_its_module(module):
    name = module.__name__.rsplit('.', 1)[-1]
    argv = [name, 'bag.mcap'] if name == 'latency' else [name]
    args = cli.build_parser().parse_args(argv)
    assert args.cmd == name
    assert args.run is module.run


def test_an_unknown_command_is_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        main(['bogus'])
    assert exc.value.code == 2
    assert "invalid choice: 'bogus'" in capsys.readouterr().err


def test_the_command_line_imports_no_benchmark_core():
    code = (
        'import sys\n'
        'import acm_tools.bench.cli\n'
        "heavy = ('scipy', 'matplotlib', 'acm_estimator.core.estimator', "
        "'acm_controller.core.controller')\n"
        'print(sorted(m for m in heavy if m in sys.modules))\n'
    )
    out = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, check=True, timeout=60
    ).stdout
    assert out.strip() == '[]'
