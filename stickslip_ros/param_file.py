"""
Write and read ROS 2 parameter files (``--params-file``).

They are the nested ``node: ros__parameters:`` YAML.

Files are written keyed ``/**/node``, so they apply to that node in any namespace.

Dotted names become nested keys; doubles are always written with a decimal
point or exponent, so ROS reads them back as doubles and not integers.
"""

from __future__ import annotations

import math
from pathlib import Path

import yaml


def _scalar(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        if math.isnan(value):
            return '.nan'
        if math.isinf(value):
            return '.inf' if value > 0 else '-.inf'
        text = repr(value)
        mantissa, e, exponent = text.partition('e')
        return (mantissa if '.' in mantissa else mantissa + '.0') + (e + exponent if e else '')
    if isinstance(value, str):
        return yaml.safe_dump(value, default_style=None).strip().removesuffix('\n...').strip()
    return str(value)


def to_yaml(node: str, values: dict, comments: dict | None = None, header: str = '') -> str:
    """
    Return the parameter file text for ``node`` with dotted-name ``values``.

    With a comment per name.
    """
    comments = comments or {}
    tree: dict = {}
    for name, value in values.items():
        *groups, leaf = name.split('.')
        level = tree
        for g in groups:
            level = level.setdefault(g, {})
        level[leaf] = (value, comments.get(name, ''))
    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    lines += [f'/**/{node}:', '  ros__parameters:']   # in any namespace

    def emit(level: dict, indent: int) -> None:
        for key, item in level.items():
            if isinstance(item, dict):
                lines.append(' ' * indent + f'{key}:')
                emit(item, indent + 2)
            else:
                value, comment = item
                lines.append(
                    ' ' * indent
                    + f'{key}: {_scalar(value)}'
                    + (f'    # {comment}' if comment else '')
                )
    emit(tree, 4)
    return '\n'.join(lines) + '\n'


def flatten(tree: dict, prefix: str = '') -> dict:
    """Nested keys to dotted names."""
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flatten(value, prefix + key + '.'))
        else:
            out[prefix + key] = value
    return out


def applies(key: str, node: str) -> bool:
    """
    Whether a parameter file's top-level ``key`` applies to the node ``node``.

    In any namespace.

    As rcl reads the keys: ``node``, ``/node``, ``/**/node``, ``/**`` (all nodes).
    """
    return key in (node, '/' + node, '/**/' + node, '/**')


def read(path: str | Path, node: str) -> dict:
    """
    Return the dotted-name parameters a parameter file gives ``node``.

    KeyError if none of its keys applies.

    Keys that apply are merged in file order, a later value over an earlier one.
    """
    doc = yaml.safe_load(Path(path).read_text()) or {}
    sections = [v['ros__parameters'] for k, v in doc.items() if applies(k, node)]
    if not sections:
        raise KeyError(node)
    out: dict = {}
    for section in sections:
        out.update(flatten(section))
    return out
