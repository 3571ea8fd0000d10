"""The --help text of a settings field: its description, choices, bounds and default."""

from __future__ import annotations

import typing
from typing import Any, Literal


def help_text_of(field: Any) -> str:
    """The field's description with its choices and default (--help shows both)."""
    text = field.description or ""
    choices = (
        [a for a in typing.get_args(field.annotation)]
        if typing.get_origin(field.annotation) is Literal
        else []
    )
    if choices:
        text += ("; " if text else "") + "one of " + ", ".join(map(str, choices))
    bounds = {
        type(m).__name__: getattr(m, type(m).__name__.lower())
        for m in field.metadata
        if type(m).__name__ in ("Ge", "Gt", "Le", "Lt")
    }
    if bounds and "one of" not in text:
        lo = (
            f"{bounds['Ge']} <= "
            if "Ge" in bounds
            else f"{bounds['Gt']} < "
            if "Gt" in bounds
            else ""
        )
        hi = (
            f" <= {bounds['Le']}"
            if "Le" in bounds
            else f" < {bounds['Lt']}"
            if "Lt" in bounds
            else ""
        )
        text += ("; " if text else "") + f"{lo}value{hi}"
    default = field.get_default(call_default_factory=True)
    if default is not None and default != [] and "default" not in text:
        shown = (
            ("yes" if default else "no")
            if isinstance(default, bool)
            else " ".join(map(str, default))
            if isinstance(default, (list, tuple))
            else default
        )
        text += f" (default: {shown})"
    return text.replace("%", "%%")
