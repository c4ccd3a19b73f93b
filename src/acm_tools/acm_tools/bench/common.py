"""Helpers the ``acm-bench`` commands share.

The machine reference (how fast this machine is), the figures engine_sim logs at the end
of a run, decibels, progress and error lines, and the ``--out`` folder.
"""

from __future__ import annotations

import argparse
import math
import re
import subprocess
import sys
import time
from pathlib import Path

__all__ = [
    'DEFAULT_OUT',
    'add_out',
    'db',
    'duration_ok',
    'engine_figures',
    'engine_loop_cpu_s',
    'error',
    'head_commit',
    'machine_reference',
    'out_folder',
    'progress',
    'record_commit',
    'run_commits',
    'source_commit',
]

DEFAULT_OUT = 'out/bench'
"""Default ``--out`` folder of every command."""

_RATIO = re.compile(r'simulated ([0-9.]+) s in ([0-9.]+) s wall .*?(\d+) deadline misses')
_LOOP_CPU = re.compile(r'simulated [0-9.]+ s in .*? deadline misses, ([0-9.]+) s CPU')


def _git(*args: str, timeout_s: float = 10.0) -> subprocess.CompletedProcess | None:
    """``git ARGS`` in the checkout this package is in; None when git cannot run."""
    try:
        return subprocess.run(
            ['git', *args],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            cwd=Path(__file__).resolve().parent,
        )
    except (OSError, subprocess.SubprocessError):
        return None


def head_commit() -> str:
    """``git rev-parse --short HEAD`` of this checkout, or 'unknown' outside one."""
    r = _git('rev-parse', '--short', 'HEAD')
    return (
        r.stdout.strip()
        if r is not None and r.returncode == 0 and r.stdout.strip()
        else ('unknown')
    )


def source_commit() -> str:
    """The commit of the code a benchmark runs (:func:`record_commit`).

    :func:`head_commit`, with ``+dirty`` when a tracked file under ``src/`` differs from
    it (the figures are then not that commit's); 'unknown' outside a git checkout.
    """
    head = head_commit()
    if head == 'unknown':
        return head
    top = _git('rev-parse', '--show-toplevel')
    src = (
        str(Path(top.stdout.strip()) / 'src') if top is not None and top.returncode == 0 else 'src'
    )
    clean = _git('diff', '--quiet', 'HEAD', '--', src, timeout_s=30.0)
    return head + ('' if clean is not None and clean.returncode == 0 else '+dirty')


COMMITS_FILE = 'commits.json'
"""In an ``--out`` folder: the commit (:func:`source_commit`) each result file was made at."""


def record_commit(out: Path, filename: str) -> None:
    """Note in ``out``/:data:`COMMITS_FILE` the commit ``filename`` was just written at."""
    import json

    path = Path(out) / COMMITS_FILE
    try:
        known = json.loads(path.read_text())
    except (OSError, ValueError):
        known = {}
    if not isinstance(known, dict):
        known = {}
    known[filename] = source_commit()
    path.write_text(json.dumps(known, indent=2, sort_keys=True) + '\n')


def run_commits(out: Path, filenames) -> dict[str, str]:
    """The recorded commit of each of ``filenames`` in ``out`` that has one."""
    import json

    try:
        known = json.loads((Path(out) / COMMITS_FILE).read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(known, dict):
        return {}
    return {f: str(known[f]) for f in filenames if f in known}


def engine_figures(text: str) -> tuple[float, float, int] | None:
    """(sim time [s], loop wall time [s], deadline misses) from engine_sim's log, or None."""
    m = _RATIO.search(text)
    if not m:
        return None
    return float(m.group(1)), float(m.group(2)), int(m.group(3))


def engine_loop_cpu_s(text: str) -> float | None:
    """engine_sim's own CPU time over its block loop [s] (its last log line), or None."""
    m = _LOOP_CPU.search(text)
    return float(m.group(1)) if m else None


def machine_reference(repeats: int = 3) -> dict[str, float]:
    """Wall times of two fixed workloads on this machine, best of ``repeats`` [s].

    ``python_loop_s``: 2e6 turns of a pure-Python loop; ``plant_core_s``: the
    mount plant core (its compiled kernel and numpy glue) over 0.2 s of sim
    time. The graph's sim/wall ratio is only comparable between runs with
    similar references. They do not catch everything: in one slow spell of
    this machine the plant core ran 1.4-1.6x slower and the graph 1.5x
    slower with up to half of its CPU idle (the virtual machine's wake-ups),
    while the Python loop did not slow down.
    """
    import numpy as np

    from acm_model.params import load_actuator_params, load_mount_params
    from acm_plant_sim.core.mount_plant import MountPlant, MountSettings

    mount, actuator = load_mount_params(), load_actuator_params()
    x = 1e-4 * np.sin(2 * np.pi * 25.0 * np.arange(200) / 20000.0)
    loop_s = plant_s = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        acc = 0
        for k in range(2_000_000):
            acc += k
        loop_s = min(loop_s, time.perf_counter() - t0)
        plant = MountPlant(MountSettings(), mount, actuator)
        t0 = time.perf_counter()
        for b in range(20):
            s = b * 10_000_000
            plant.advance(s, s + 10_000_000, x_start_ns=s, x_rate_hz=20000.0, x_m=x)
        plant_s = min(plant_s, time.perf_counter() - t0)
    return {'python_loop_s': round(loop_s, 4), 'plant_core_s': round(plant_s, 4)}


def db(a: float, b: float) -> float:
    """``20 log10(a / b)`` [dB]; inf when ``b`` is not positive."""
    return 20 * math.log10(a / b) if b > 0 else float('inf')


def progress(message: str) -> None:
    """Print a progress line at once (flushed: the runs take minutes)."""
    print(message, flush=True)


def error(message: str, *, prog: str = 'acm-bench') -> None:
    """Print ``prog: message`` to stderr, the one line a bad input or a failed run gives."""
    print(f'{prog}: {message}', file=sys.stderr)


def duration_ok(duration_s: float) -> bool:
    """Whether ``--duration`` is a sim time > 0 s; says so on stderr when it is not."""
    if duration_s <= 0:
        error(f'--duration {duration_s:g}: expected a sim time > 0 s')
        return False
    return True


def add_out(parser: argparse.ArgumentParser, help_text: str = 'output folder') -> None:
    """Add the ``--out`` folder option (default :data:`DEFAULT_OUT`) to ``parser``."""
    parser.add_argument('--out', default=DEFAULT_OUT, help=help_text)


def out_folder(args: argparse.Namespace) -> Path:
    """``args.out`` as a path, created if need be."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return out
