"""Structural checks against the typing protocols of fesnow (``elements.protocol``, ``explicit.protocol``,
``run.hooks``): which methods an object lacks. Used instead of ``isinstance`` with runtime-checkable
protocols, whose answers the ABC machinery caches per class."""
from __future__ import annotations


def methods(protocol) -> tuple[str, ...]:
    """The public methods a protocol class declares (its own and its protocol bases')."""
    out = []
    for cls in reversed(protocol.__mro__):
        if cls is object or not getattr(cls, "_is_protocol", False):
            continue
        out += [k for k, v in vars(cls).items() if callable(v) and not k.startswith("_") and k not in out]
    return tuple(out)


def missing(obj, protocol) -> list[str]:
    """The methods of ``protocol`` that ``obj`` does not have."""
    return [m for m in methods(protocol) if not callable(getattr(obj, m, None))]


def implements(obj, protocol) -> bool:
    return not missing(obj, protocol)


def require(obj, protocol, what: str) -> None:
    """Raise TypeError "<what> lacks [...] (<module>)" if ``obj`` lacks methods of ``protocol``."""
    lacks = missing(obj, protocol)
    if lacks:
        raise TypeError(f"{what} lacks {lacks} ({protocol.__module__})")
