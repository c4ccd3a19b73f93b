"""What the shipped viewer layouts plot, checked against a bag's topics and message types.

A layout names topics and message fields as text; a renamed topic or field leaves a panel
empty without a word in Foxglove or PlotJuggler. :func:`layout_problems` finds every path
of ``acm_bringup``'s layouts that a bag cannot fill: a topic the bag lacks, a field its type
lacks, an index on a field that is no array, a script input or output that does not match.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

LAYOUTS = Path(__file__).resolve().parents[2] / 'src' / 'acm_bringup' / 'layouts'
FOXGLOVE = LAYOUTS / 'acm_graph.foxglove.json'
PLOTJUGGLER = LAYOUTS / 'acm_graph.plotjuggler.xml'
_SCRIPT_PREFIX = '/studio_script/'


def _field_problem(msgtype: str, fields: list[str], fielddefs: dict) -> str | None:
    """Why ``fields`` (``name`` or ``name[i]`` each) do not resolve in ``msgtype``, or None."""
    for k, part in enumerate(fields):
        m = re.fullmatch(r'(\w+)(\[\d+\])?', part)
        if m is None:
            return f'{part!r} is not a field name'
        defs = dict(fielddefs[msgtype][1])
        if m.group(1) not in defs:
            return f'{msgtype} has no field {m.group(1)!r}'
        node, detail = defs[m.group(1)]
        kind = getattr(node, 'name', str(node))
        if kind in ('ARRAY', 'SEQUENCE'):
            elem_node, elem = detail[0]
            if m.group(2) is None and k < len(fields) - 1:
                return f'{msgtype}.{m.group(1)} is an array: index it'
            node, detail = elem_node, elem
            kind = getattr(node, 'name', str(node))
        elif m.group(2) is not None:
            return f'{msgtype}.{m.group(1)} is not an array'
        if kind == 'NAME':
            msgtype = detail
        elif k < len(fields) - 1:
            return f'{msgtype}.{m.group(1)} has no fields'
    return None


def _script(layout: dict) -> tuple[list[str], str, set[str], set[str]]:
    """Inputs, output topic, output fields and message fields read of the layout's script."""
    inputs, output, out_fields, read = [], '', set(), set()
    for node in layout.get('userNodes', {}).values():
        code = node['sourceCode']
        got = re.search(r'export const inputs = \[([^\]]*)\]', code)
        inputs += re.findall(r'"([^"]+)"', got.group(1)) if got else []
        got = re.search(r'export const output = "([^"]+)"', code)
        output = got.group(1) if got else ''
        body = re.search(r'type Output = \{([^}]*)\}', code)
        out_fields |= set(re.findall(r'(\w+)\??:', body.group(1))) if body else set()
        read |= set(re.findall(r'event\.message\.(\w+)', code))
    return inputs, output, out_fields, read


def foxglove_problems(topics: dict[str, str], fielddefs: dict, layout: dict) -> list[str]:
    """Problems of a Foxglove layout's message paths against a bag's ``topics`` (name: type)."""
    out = []
    inputs, output, out_fields, read = _script(layout)
    for topic in inputs:
        if topic not in topics:
            out.append(f'script input {topic}: not in the bag')
    for name in read:  # every field the script reads must be in one of its inputs' types
        if all(_field_problem(topics[t], [name], fielddefs) for t in inputs if t in topics):
            out.append(f'script reads message.{name}: none of its inputs has it')
    for panel, cfg in layout['configById'].items():
        paths = [p['value'] for p in cfg.get('paths', [])]
        if 'topicToRender' in cfg:
            paths.append(cfg['topicToRender'])
        for path in paths:
            topic, _, rest = path.partition('.')
            fields = rest.split('.') if rest else []
            if topic.startswith(_SCRIPT_PREFIX):
                if topic != output or len(fields) != 1 or fields[0] not in out_fields:
                    out.append(f"{panel}: {path}: not an output of the layout's script")
            elif topic not in topics:
                out.append(f'{panel}: {path}: topic not in the bag')
            else:
                why = _field_problem(topics[topic], fields, fielddefs)
                if why:
                    out.append(f'{panel}: {path}: {why}')
    return out


def plotjuggler_problems(topics: dict[str, str], fielddefs: dict, root: ET.Element) -> list[str]:
    """Problems of a PlotJuggler layout's curves (``/topic/field[i]``) against a bag."""
    out = []
    for curve in root.iter('curve'):
        name = curve.get('name', '')
        topic = max((t for t in topics if name.startswith(t + '/')), key=len, default=None)
        if topic is None:
            out.append(f'{name}: no topic of the bag')
            continue
        why = _field_problem(topics[topic], name[len(topic) + 1 :].split('/'), fielddefs)
        if why:
            out.append(f'{name}: {why}')
    return out


def layout_problems(bag_topics: dict[str, str], fielddefs: dict) -> list[str]:
    """Every problem of both shipped layouts against a bag's topics and types."""
    fox = json.loads(FOXGLOVE.read_text())
    pj = ET.parse(PLOTJUGGLER).getroot()
    return foxglove_problems(bag_topics, fielddefs, fox) + plotjuggler_problems(
        bag_topics, fielddefs, pj
    )
