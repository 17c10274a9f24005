"""Number parsing as the dome firmwares do it (C ``atoi``, Arduino ``String.toInt``)."""

from __future__ import annotations


def leading_int(text: str) -> int:
    """Optional sign and leading digits after blanks; anything else gives 0.

    This is C ``atoi`` and, on the short fields the firmwares parse, Arduino's
    ``String.toInt()`` too.
    """
    s = text.lstrip(" \t\r\n")
    sign = 1
    if s[:1] in ("+", "-"):
        sign = -1 if s[0] == "-" else 1
        s = s[1:]
    n = 0
    while n < len(s) and s[n].isdigit():
        n += 1
    return sign * int(s[:n]) if n else 0
