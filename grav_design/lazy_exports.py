"""PEP 562 lazy exports of a package: its public names imported from their submodules on first use.

    __getattr__, __dir__ = lazy_exports(globals(), {"Hand": "model", ...}, ("model", ...))

``names`` maps a public name to the submodule defining it; ``submodules`` are reachable as
attributes (``package.model``) as when the package imported them eagerly. A resolved name is
stored in the package's namespace, so later look-ups skip ``__getattr__``.
"""

from __future__ import annotations

import importlib
from typing import Any, Callable, Iterable, Mapping


def lazy_exports(
    namespace: dict[str, Any], names: Mapping[str, str], submodules: Iterable[str] = ()
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of the package whose globals are ``namespace``."""
    package = namespace["__name__"]
    subs = frozenset(submodules)

    def __getattr__(name: str) -> Any:
        if name in subs:
            return importlib.import_module(f"{package}.{name}")
        mod = names.get(name)
        if mod is None:
            raise AttributeError(f"module '{package}' has no attribute '{name}'")
        value = getattr(importlib.import_module(f"{package}.{mod}"), name)
        namespace[name] = value  # later look-ups skip __getattr__
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(names))

    return __getattr__, __dir__
