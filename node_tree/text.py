"""Short quotations of user values for error messages.

Why: an error names what is wrong and where, and quotes the offending value; a value can be a
10 MB string or a huge list, and a message must stay one readable line. The pure packages that
may not import each other otherwise (robot, handnet) may import this module
(tests/test_layering.py).
"""

from __future__ import annotations

EXCERPT_LIMIT = 60


def excerpt(value: object, limit: int = EXCERPT_LIMIT) -> str:
    """`repr(value)`, cut to about `limit` characters with the full length said when longer;
    lone surrogates and other unprintable characters are escaped, so the message encodes."""
    try:
        text = repr(value)
    except (TypeError, ValueError, RecursionError):  # a value whose repr fails is still named
        text = f"<{type(value).__name__}>"
    text = text.encode("ascii", "backslashreplace").decode("ascii") \
        if not text.isprintable() else text
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"
