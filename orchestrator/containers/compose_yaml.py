"""The YAML text of the files that ``compose`` and ``stack`` write (compose file format).

PyYAML's safe dumper, with two choices made for people who read the files: a list of scalars (a
command, a port list) stays on one line, and every value is written out where it is used (no
anchors or aliases). :class:`FileMode` writes a file mode the way the compose documentation does
(``mode: 0400``: YAML 1.1 reads a leading 0 as octal, as the Docker CLI does). A string enum
(:class:`swarm.scenario.model.Clock`) is written as its plain string.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from typing import Any

import yaml


class FileMode(int):
    """A file mode (an ``int``) written in octal, e.g. ``FileMode(0o400)`` -> ``0400``."""


class _ComposeDumper(yaml.SafeDumper):
    def ignore_aliases(self, data: Any) -> bool:
        return True


def _represent_list(dumper: yaml.SafeDumper, value: list[Any]) -> yaml.Node:
    flat = not any(isinstance(v, Mapping | list) for v in value)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", value, flow_style=flat)


def _represent_mode(dumper: yaml.SafeDumper, value: FileMode) -> yaml.Node:
    return dumper.represent_scalar("tag:yaml.org,2002:int", f"0{int(value):o}")


_ComposeDumper.add_representer(list, _represent_list)
_ComposeDumper.add_representer(FileMode, _represent_mode)
_ComposeDumper.add_multi_representer(enum.StrEnum, yaml.SafeDumper.represent_str)


def to_yaml(doc: Mapping[str, Any]) -> str:
    """YAML text of nested dicts, lists and scalars: block mappings in their order, flow lists of
    scalars, no line folded."""
    return yaml.dump(doc, Dumper=_ComposeDumper, sort_keys=False, default_flow_style=False, width=1 << 20)
