"""cagetrack: cage-based tracking of performance animation (Savoye & Franco 2010)."""

from __future__ import annotations

import importlib
import sys

__version__ = "0.1.0"


def _public_names(package: str, modules: dict[str, list[str]]):
    """``__all__``, ``__getattr__`` and ``__dir__`` of a subpackage whose public names
    live in its modules, ``{module: [names]}``.

    A module is imported when one of its names is first asked for (``from
    cagetrack.capture import load_capture`` imports ``capture.folder`` only), so that
    importing a subpackage costs nothing and each stage loads what it uses. A name that
    is also a module's name (``coords.deform``) is bound at once, so that importing the
    module cannot shadow it.
    """
    where: dict[str, str] = {}
    for module, names in modules.items():
        for name in names:
            if name in where:
                raise ValueError(f"{package}: {name} in both {where[name]} and {module}")
            where[name] = module
    namespace = vars(sys.modules[package])

    def __getattr__(name: str):
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{where[name]}"), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(where))

    for name in where.keys() & modules.keys():
        __getattr__(name)
    return sorted(where), __getattr__, __dir__
