"""Safe pieces of generated C source: identifiers, comments, string literals, numbers.

Every text that comes from a user or a file (controller names, signal names, plant
metadata, units) reaches a generated header only through these functions, so it can
never end a comment, a string literal or a preprocessor line:

- :func:`c_ident` maps a name to ``[a-z0-9_]`` (not starting with a digit);
- :func:`c_comment` keeps printable ASCII only (newlines, other control characters and
  non-ASCII are written as the visible text ``\\xNN`` / ``\\uNNNN``), breaks every
  ``*/`` and ``/*`` and every ``??`` (C99 trigraphs such as ``??/``, a backslash, are
  replaced before comments end);
- :func:`c_string` writes a C string literal with every character outside printable
  ASCII, every quote, backslash and ``?`` as an octal escape;
- :func:`c_double` / :func:`c_int` print finite numbers only (``%.17g`` round-trips a
  double exactly) and reject anything else.
"""

from __future__ import annotations

import math
import numbers
import re

from controllers.errors import DesignError

__all__ = ["c_comment", "c_double", "c_ident", "c_int", "c_string"]

_PRINTABLE = {chr(c) for c in range(0x20, 0x7F)}


def c_ident(name: str, prefix: str = "c_") -> str:
    """A C identifier fragment for ``name``: lower case ``[a-z0-9_]``.

    Raises
    ------
    DesignError
        If ``name`` is not a string or is empty.
    """
    if not isinstance(name, str) or not name:
        raise DesignError(f"a C name must be a non-empty string, not {name!r}")
    s = re.sub(r"[^0-9a-zA-Z_]", "_", name).lower()
    return s if not s[0].isdigit() else f"{prefix}{s}"


def _visible(text: str) -> str:
    out = []
    for ch in str(text):
        if ch in _PRINTABLE:
            out.append(ch)
        elif ord(ch) < 0x100:
            out.append(f"\\x{ord(ch):02x}")
        else:
            out.append(f"\\u{ord(ch):04x}")
    return "".join(out)


def c_comment(text: str, limit: int = 400) -> str:
    """``text`` made safe inside a ``/* ... */`` comment (one line, at most ``limit``
    characters before the safe-guarding)."""
    s = _visible(str(text)[:limit])
    # "*/" would end the comment, "/*" warns (-Wcomment), "??" may start a trigraph.
    while "*/" in s or "/*" in s or "??" in s:
        s = s.replace("*/", "* /").replace("/*", "/ *").replace("??", "? ?")
    return s


def c_string(text: str) -> str:
    """A C string literal (with the quotes) whose value is the UTF-8 bytes of ``text``."""
    out = ['"']
    for b in str(text).encode("utf-8"):
        ch = chr(b)
        if ch in _PRINTABLE and ch not in '"\\?':
            out.append(ch)
        else:
            out.append(f"\\{b:03o}")
    out.append('"')
    return "".join(out)


def c_double(x) -> str:
    """``x`` as a C double literal with 17 significant digits (exact round trip).

    Raises
    ------
    DesignError
        If ``x`` is not a finite real number.
    """
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise DesignError(f"a C number must be a finite real number, not {x!r}") from None
    if isinstance(x, bool) or not math.isfinite(v):
        raise DesignError(f"a C number must be a finite real number, not {x!r}")
    s = f"{v:.17g}"
    return s if any(c in s for c in ".en") else f"{s}.0"


def c_int(x) -> str:
    """``x`` as a C int literal; rejects non-integers and booleans."""
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise DesignError(f"a C index must be an integer, not {x!r}")
    v = float(x)
    if not math.isfinite(v) or int(v) != v or abs(v) > 2**31 - 1:
        raise DesignError(f"a C index must be an integer, not {x!r}")
    return str(int(v))
