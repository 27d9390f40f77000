"""YAML documents, read by libyaml's parser when PyYAML has it: the same documents as
``yaml.safe_load``'s, about ten times faster than its pure-Python parser."""

from __future__ import annotations

import yaml

_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(stream):
    """``yaml.safe_load`` of a str, bytes or open file.

    Raises
    ------
    yaml.YAMLError
        The pure-Python parser's (a document libyaml refuses is read again by it, for the
        same messages as ``yaml.safe_load``'s).
    """
    try:
        return yaml.load(stream, Loader=_LOADER)
    except yaml.YAMLError:
        if hasattr(stream, "seek"):
            stream.seek(0)
        return yaml.safe_load(stream)
