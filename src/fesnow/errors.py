"""Errors raised while reading a case file (each names the key and the offending value), bad command
input, and the commands' exit statuses."""
from __future__ import annotations

import difflib
from collections.abc import Iterable


#: exit statuses of the commands (docs/reliability.md)
EXIT_OK, EXIT_POINT_FAILED, EXIT_BAD_INPUT, EXIT_RUN_FAILED, EXIT_NOT_CONVERGED, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130


class BadInput(ValueError):
    """A command-line argument or file that fesnow cannot use (exit status 2)."""


class CaseError(ValueError):
    """An invalid case file; ``str(err)`` names the dotted key and the value."""


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest choice (a choice the word begins, such as 'gravity' of
    'gravity_mps2', before a merely similar one), or an empty string."""
    choices = list(choices)
    close = [c for c in choices if word and c.startswith(word)][:1] \
        or difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def preset_values(presets: dict, preset, where: str, owner: str, error: type[Exception] = CaseError) -> dict:
    """The values of the preset named ``preset`` (a material or friction law's ``presets``); an unknown name
    raises ``error`` naming ``where.preset``, the owner ("law 'x'") and the known presets."""
    if preset not in presets:
        raise error(f"{where}.preset = {preset!r}: unknown preset for {owner}"
                    f"{did_you_mean(str(preset), presets)}; known: {sorted(presets)}")
    return presets[preset]
