"""Options spelled as strings are checked when their object is built: a typo is a one-line error naming the
allowed values, never a silent fall into another branch."""

from __future__ import annotations


def check_choice(owner: str, name: str, value, allowed: tuple) -> None:
    """Raise unless ``value`` is one of ``allowed``.

    Raises:
        ValueError: ``"<owner>.<name> must be one of 'a', 'b'; got 'x'"`` (one line).
    """
    if value not in allowed:
        raise ValueError(f"{owner}.{name} must be one of {', '.join(repr(a) for a in allowed)}; got {value!r}")
