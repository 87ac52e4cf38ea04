"""The error type and message helpers every parameter check shares (no other sea_control import).

:class:`ParamError` is what a refused value raises; :func:`short_repr` and
:func:`did_you_mean` shape the "what, where, what was expected" of its message.
Re-exported by :mod:`sea_control.params`; :mod:`sea_control.params_files` imports
them from here, so that neither module needs the other to be imported first.
"""
from __future__ import annotations

import difflib
from typing import Any, Iterable

class ParamError(ValueError):
    """A parameter value was rejected; ``str(err)`` says what, where and why."""


#: Longest ``repr`` of a value echoed in a message (a 100 kB ``-p model:=...`` made a 100 kB error line).
REPR_MAX = 200


def short_repr(value: Any, limit: int = REPR_MAX) -> str:
    """``repr(value)``, cut to ``limit`` characters with ``...`` for a message.

    >>> len(short_repr("x" * 1000)), short_repr("x" * 1000)[-5:], short_repr(50.0)
    (200, 'xx...', '50.0')
    """
    r = repr(value)
    return r if len(r) <= limit else r[:limit - 3] + "..."


def did_you_mean(name: str, names: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``names`` to a misspelt ``name``, or ``""``.

    >>> did_you_mean("K_kk", ["K_k", "B_k"]), did_you_mean("zzz", ["K_k"])
    (" (did you mean 'K_k'?)", '')
    """
    near = difflib.get_close_matches(name, list(names), n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""
