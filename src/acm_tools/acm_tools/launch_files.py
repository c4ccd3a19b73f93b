"""The graph's XML launch files, read and checked without ``launch`` (and run: ``acm-launch``).

``ros2 launch acm_bringup idle_closed_loop.launch.xml`` needs ``launch`` and ``launch_ros``,
which a system ROS 2 install has and PyPI does not. This module reads the subset of the
ROS 2 launch XML format the project's launch files use, as ``launch_xml`` does, and:

* checks a file against an installed workspace (:func:`check`): every ``pkg`` is installed,
  every ``exec`` is one of its executables (``<prefix>/lib/<pkg>/``, where ``ros2 run`` and
  ``launch_ros`` look), every parameter file exists, every ``$(var X)`` names a declared
  argument, every required argument is given, and nothing outside the subset appears (an
  element, attribute or substitution it does not know is refused rather than ignored);
* resolves each ``<node>`` into the command line ``launch_ros`` would give it
  (:func:`resolve`, :meth:`LaunchNode.ros_args`): its ``args``, ``-r __node:=NAME``, then its
  parameter files and inline parameters in their order (inline values typed as YAML, as
  ``launch`` does);
* runs a file (``acm-launch PKG FILE [name:=value ...]``): every node at once, as ``launch``
  starts them, until a node marked ``on_exit="shutdown"`` exits (a file without one: until
  interrupted); then the others get SIGINT.

The subset: ``<launch>``, ``<arg name default description>``, ``<node pkg exec name args
namespace output on_exit>`` with ``<param from>``, ``<param name value>`` and ``<remap from to>``;
substitutions ``$(var NAME)`` and ``$(find-pkg-share PKG)``.
"""

from __future__ import annotations

import argparse
import re
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from acm_graph import qos

ATTRIBUTES = {
    'launch': set(),
    'arg': {'name', 'default', 'description'},
    'node': {'pkg', 'exec', 'name', 'namespace', 'args', 'output', 'on_exit'},
    'param': {'name', 'value', 'from'},
    'remap': {'from', 'to'},
}
"""Elements of the subset and the attributes each may carry."""

_SUBST = re.compile(r'\$\(([^()]*)\)')


class LaunchFileError(ValueError):
    """A launch file outside the subset, or wrong against the workspace (one line)."""


@dataclass(frozen=True)
class Workspace:
    """Installed packages under one or more prefixes (``install/<pkg>`` or ``/opt/ros``)."""

    prefixes: tuple[Path, ...]

    def share(self, pkg: str) -> Path | None:
        """``<prefix>/share/<pkg>`` of the first prefix that has it."""
        for p in self.prefixes:
            d = p / 'share' / pkg
            if (d / 'package.xml').is_file():
                return d
        return None

    def executable(self, pkg: str, exe: str) -> Path | None:
        """``<prefix>/lib/<pkg>/<exe>`` as ``ros2 run`` finds it, or None."""
        for p in self.prefixes:
            f = p / 'lib' / pkg / exe
            if f.is_file():
                return f
        return None

    def executables(self, pkg: str) -> list[str]:
        """Every executable of ``pkg`` (for the message naming what there is)."""
        return sorted(
            {
                f.name
                for p in self.prefixes
                if (p / 'lib' / pkg).is_dir()
                for f in (p / 'lib' / pkg).iterdir()
            }
        )


@dataclass
class LaunchNode:
    """One ``<node>`` resolved: what ``launch_ros`` would start."""

    pkg: str
    exec: str
    name: str
    namespace: str = ''
    """'' (the root) or /NAME, as ``-r __ns:=`` gives it."""
    args: list[str] = field(default_factory=list)
    parameters: list[Path | dict[str, object]] = field(default_factory=list)
    """Parameter files and blocks of inline parameters, in the file's order."""
    remaps: list[tuple[str, str]] = field(default_factory=list)
    shutdown_on_exit: bool = False

    @property
    def full_name(self) -> str:
        """``/NAMESPACE/NAME`` (``/NAME`` in the root), as the block protocol names it."""
        return f'{self.namespace}/{self.name}'

    def inline(self) -> dict[str, object]:
        """Every inline ``<param name value>`` (later ones win)."""
        out: dict[str, object] = {}
        for p in self.parameters:
            if isinstance(p, dict):
                out.update(p)
        return out

    def ros_args(self, write_params) -> list[str]:
        """``--ros-args`` of the node; ``write_params(dict) -> Path`` writes an inline block."""
        out = ['-r', f'__node:={self.name}']
        if self.namespace:
            out += ['-r', f'__ns:={self.namespace}']
        for a, b in self.remaps:
            out += ['-r', f'{a}:={b}']
        for p in self.parameters:
            out += ['--params-file', str(p if isinstance(p, Path) else write_params(p))]
        return out


def _typed(text: str) -> object:
    """A parameter value as ``launch`` types it: YAML scalar or list, else the string."""
    try:
        v = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    scalar = (bool, int, float, str)
    if isinstance(v, scalar) or (
        isinstance(v, list) and v and all(isinstance(x, scalar) for x in v)
    ):
        return v
    return text


def _where(el: ET.Element) -> str:
    keys = [k for k in ('name', 'exec', 'from') if k in el.attrib]
    inside = ' '.join(f'{k}="{el.attrib[k]}"' for k in keys)
    return f'<{el.tag}{" " + inside if inside else ""}>'


def resolve(
    path: str | Path, given: Mapping[str, str], workspace: Workspace
) -> tuple[dict[str, str], list[LaunchNode]]:
    """The arguments and the nodes of a launch file with the arguments ``given``.

    Raises
    ------
    LaunchFileError
        One line naming the file, the element and what is wrong with it.
    """
    path = Path(path)

    def fail(msg: str) -> LaunchFileError:
        return LaunchFileError(f'{path}: {msg}')

    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise fail(f'not a readable XML file ({exc})') from None
    if root.tag != 'launch':
        raise fail(f'root element <{root.tag}>: expected <launch>')
    for el in root.iter():
        if el.tag not in ATTRIBUTES:
            raise fail(f'<{el.tag}> is not an element this project uses (no check for it)')
        extra = set(el.attrib) - ATTRIBUTES[el.tag]
        if extra:
            raise fail(f'{_where(el)}: unknown attribute {sorted(extra)[0]!r}')

    declared = [el for el in root if el.tag == 'arg']
    names = [a.get('name', '') for a in declared]
    unknown = sorted(set(given) - set(names))
    if unknown:
        raise fail(f'no argument {unknown[0]!r} (arguments: {", ".join(names) or "none"})')
    values: dict[str, str] = {}
    for a in declared:
        name = a.get('name')
        if not name:
            raise fail('<arg> without a name')
        if name in given:
            values[name] = given[name]
        elif 'default' in a.attrib:
            values[name] = a.attrib['default']
        else:
            raise fail(f'argument {name!r} is required ({name}:=VALUE)')

    def subst(text: str, el: ET.Element) -> str:
        def one(m: re.Match) -> str:
            kind, _, what = m.group(1).strip().partition(' ')
            what = what.strip()
            if kind == 'var':
                if what not in values:
                    raise fail(f'{_where(el)}: $(var {what}) names no declared <arg>')
                return values[what]
            if kind == 'find-pkg-share':
                share = workspace.share(what)
                if share is None:
                    raise fail(f'{_where(el)}: $(find-pkg-share {what}): package not installed')
                return str(share)
            raise fail(f'{_where(el)}: substitution $({m.group(1)}) is not one this project uses')

        return _SUBST.sub(one, text)

    nodes: list[LaunchNode] = []
    for el in root:
        if el.tag != 'node':
            if el.tag != 'arg':
                raise fail(f'<{el.tag}> belongs inside a <node>')
            continue
        pkg, exe = el.get('pkg'), el.get('exec')
        if not pkg or not exe:
            raise fail(f'{_where(el)}: a <node> needs pkg and exec')
        if workspace.share(pkg) is None:
            raise fail(f'{_where(el)}: package {pkg!r} is not installed')
        if workspace.executable(pkg, exe) is None:
            raise fail(
                f'{_where(el)}: package {pkg} has no executable {exe!r} '
                f'(it has: {", ".join(workspace.executables(pkg)) or "none"})'
            )
        node = LaunchNode(pkg=pkg, exec=exe, name=subst(el.get('name', exe), el))
        node.args = subst(el.get('args', ''), el).split()
        ns = subst(el.get('namespace', ''), el).rstrip('/')
        if ns and not qos.is_namespace(ns):
            raise fail(f'{_where(el)}: namespace {ns!r} is not /NAME')
        node.namespace = ns
        on_exit = el.get('on_exit')
        if on_exit not in (None, 'shutdown'):
            raise fail(f'{_where(el)}: on_exit="{on_exit}": expected "shutdown"')
        node.shutdown_on_exit = on_exit == 'shutdown'
        for child in el:
            if child.tag == 'param' and 'from' in child.attrib:
                if set(child.attrib) != {'from'}:
                    raise fail(f'{_where(child)}: a parameter file takes no name or value')
                f = Path(subst(child.attrib['from'], child))
                if not f.is_file():
                    raise fail(f'{_where(el)}: parameter file {f} does not exist')
                node.parameters.append(f)
            elif child.tag == 'param':
                if set(child.attrib) != {'name', 'value'}:
                    raise fail(f'{_where(child)}: expected name and value (or from)')
                if not node.parameters or not isinstance(node.parameters[-1], dict):
                    node.parameters.append({})
                block = node.parameters[-1]
                assert isinstance(block, dict)
                block[child.attrib['name']] = _typed(subst(child.attrib['value'], child))
            elif child.tag == 'remap':
                if set(child.attrib) != {'from', 'to'}:
                    raise fail(f'{_where(child)}: expected from and to')
                node.remaps.append(
                    (subst(child.attrib['from'], child), subst(child.attrib['to'], child))
                )
            else:
                raise fail(f'{_where(child)} does not belong inside a <node>')
        nodes.append(node)
    seen = [n.full_name for n in nodes]
    dup = sorted({n for n in seen if seen.count(n) > 1})
    if dup:
        raise fail(f'two nodes named {dup[0]!r}')
    return values, nodes


def check(path: str | Path, given: Mapping[str, str], workspace: Workspace) -> list[LaunchNode]:
    """:func:`resolve` plus the graph's own rule: the time source waits for nodes of the file.

    engine_sim's ``participants`` and replay's ``--participants`` must each name a node the
    file starts (a misspelt one would hold the first block for the startup timeout); the
    time source ends the launch (``on_exit="shutdown"``), and no other node does. A file
    without a time source (the nodes a bag player outside the launch drives) may have no
    node that ends it: it runs until interrupted.
    """
    _, nodes = resolve(path, given, workspace)
    names = {n.full_name.lstrip('/') for n in nodes}
    sources = []
    for n in nodes:
        waits: list[str] = []
        plist = n.inline().get('participants')
        if isinstance(plist, list):
            waits += [str(x) for x in plist]
        if '--participants' in n.args:
            i = n.args.index('--participants') + 1
            while i < len(n.args) and not n.args[i].startswith('--'):
                waits.append(n.args[i])
                i += 1
        if waits:
            sources.append(n.name)
        for w in waits:
            if w.lstrip('/') not in names and w not in ('auto', ''):
                raise LaunchFileError(
                    f'{path}: node {n.name} waits for participant {w!r}, which the file does '
                    f'not start (it starts: {", ".join(sorted(names))})'
                )
    ends = [n.name for n in nodes if n.shutdown_on_exit]
    if len(ends) > 1 or (sources and ends != sources[:1]):
        expected = f'the time source, {sources[0]}' if sources else 'one at most'
        raise LaunchFileError(
            f'{path}: {len(ends)} nodes end the launch (on_exit="shutdown"{": " if ends else ""}'
            f'{", ".join(ends)}): expected {expected}'
        )
    return nodes


def find_launch_file(pkg_or_path: str, file: str | None, workspace: Workspace) -> Path:
    """``PKG FILE`` as ``ros2 launch`` takes it (``share/PKG/launch/FILE``), or a path."""
    if file is None:
        return Path(pkg_or_path)
    share = workspace.share(pkg_or_path)
    if share is None:
        raise LaunchFileError(f'package {pkg_or_path!r} is not installed')
    for cand in (share / 'launch' / file, share / file):
        if cand.is_file():
            return cand
    have = (
        sorted(p.name for p in (share / 'launch').glob('*.launch.*'))
        if (share / 'launch').is_dir()
        else []
    )
    raise LaunchFileError(
        f'package {pkg_or_path} has no launch file {file!r} (it has: {", ".join(have) or "none"})'
    )


def workspace_from_environment() -> Workspace:
    """The prefixes of ``AMENT_PREFIX_PATH`` (``source env.sh``), as ``ros2 launch`` uses."""
    import os

    prefixes = [Path(p) for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return Workspace(tuple(prefixes))


def main(argv: list[str] | None = None) -> int:
    """``acm-launch``: check and run one of the graph's launch files without ``launch``."""
    p = argparse.ArgumentParser(
        prog='acm-launch',
        description=(
            'Run a launch file of the ACM graph as `ros2 launch PKG FILE name:=value` would, '
            'where launch is not installed (the PyPI wheels): every node at once, until the '
            'node with on_exit="shutdown" exits. Only the launch XML the project uses.'
        ),
    )
    p.add_argument('package', help='package (e.g. acm_bringup), or the path of a launch file')
    p.add_argument('rest', nargs='*', help='launch file name, then arguments name:=value')
    p.add_argument(
        '--check', action='store_true', help='check the file, print the commands, run nothing'
    )
    p.add_argument(
        '--logs',
        default='out/launch/logs',
        help="folder for each node's log (default %(default)s)",
    )
    p.add_argument('--show-args', action='store_true', help="list the file's arguments and exit")
    a = p.parse_args(argv)
    rest = list(a.rest)
    file = rest.pop(0) if rest and ':=' not in rest[0] else None
    given: dict[str, str] = {}
    for r in rest:
        k, sep, v = r.partition(':=')
        if not sep or not k:
            print(f'acm-launch: {r!r}: expected an argument as name:=value', file=sys.stderr)
            return 2
        given[k] = v
    ws = workspace_from_environment()
    try:
        path = find_launch_file(a.package, file, ws)
        if a.show_args:
            root = ET.parse(path).getroot()
            for el in root.iter('arg'):
                d = el.get('default')
                print(
                    f'{el.get("name")}: {el.get("description", "")}'
                    + (f' (default {d!r})' if d is not None else ' (required)')
                )
            return 0
        nodes = check(path, given, ws)
    except (LaunchFileError, ET.ParseError, OSError) as exc:
        print(f'acm-launch: {exc}', file=sys.stderr)
        return 2
    return _run(path, nodes, ws, Path(a.logs), dry=a.check)


def _run(path: Path, nodes: list[LaunchNode], ws: Workspace, logs: Path, *, dry: bool) -> int:
    import signal
    import time

    from acm_tools.graph_runner import GraphRunner

    logs.mkdir(parents=True, exist_ok=True)
    count = [0]

    def write(block: dict[str, object]) -> Path:
        count[0] += 1
        f = logs / f'inline_params_{count[0]}.yaml'
        f.write_text(yaml.safe_dump({'/**': {'ros__parameters': block}}, sort_keys=False))
        return f

    if dry:
        for n in nodes:
            print(
                ' '.join(
                    [str(ws.executable(n.pkg, n.exec)), *n.args, '--ros-args', *n.ros_args(write)]
                )
            )
        print(f'acm-launch: {path}: {len(nodes)} nodes, checked')
        return 0
    runner = GraphRunner(logs)
    print(
        f'acm-launch: {path.name}: {", ".join(n.full_name.lstrip("/") for n in nodes)}; '
        f'logs in {logs}',
        flush=True,
    )
    ender = None
    interrupted = False

    def on_term(*_: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    try:
        for n in nodes:
            label = n.full_name.strip('/').replace('/', '_')  # (its log: LABEL.log)
            run = runner.start(n.pkg, n.exec, *n.ros_args(write), name=label, args=n.args)
            if n.shutdown_on_exit:
                ender = run
        while ender is None or ender.proc.poll() is None:  # (no ender: until interrupted)
            dead = runner.failed()
            if dead:
                print(
                    f'acm-launch: {dead[0].name} exited with {dead[0].proc.returncode}; '
                    f'see {dead[0].log_path}',
                    file=sys.stderr,
                )
                break
            time.sleep(0.2)
    except KeyboardInterrupt:
        interrupted = True
    codes = runner.stop()
    bad = {k: v for k, v in codes.items() if v not in (0, None)}
    if bad and not interrupted:
        print(f'acm-launch: nodes failed: {bad}; logs in {logs}', file=sys.stderr)
        return 1
    why = 'interrupted' if interrupted else f'{ender.name if ender else "?"} ended the launch'
    print(f'acm-launch: done ({why}); logs in {logs}')
    return 130 if interrupted else 0


if __name__ == '__main__':
    sys.exit(main())
