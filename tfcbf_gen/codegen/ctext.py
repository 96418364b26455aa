"""Text from a spec into generated C: the one escaping function.

Every text that a user wrote and that the generated C carries (the spec's description, the
spec file's name, the task texts, agent names in the header's comments) goes through
:func:`comment`.  The C sees it only inside a block comment ``/* ... */``, so what must
not survive is what can end the comment or change what the compiler reads around it:

* ``*/`` ends the comment (what follows would be compiled): written ``* /``;
* ``/*`` inside a comment is a ``-Wcomment`` warning (an error under ``-Werror``): ``/ *``;
* ``??`` starts a trigraph (``??/`` is a backslash under ``-std=c99``): ``? ?``;
* a line break, or a backslash at the end of the line (it would splice the next line into
  the comment, and ``-Wcomment`` warns): the text is put on one line (every run of white
  space, line breaks included, becomes one space) and a trailing backslash gets a ``.``;
* control characters (NUL, escape, ...) become ``?``.

Everything else (non-ASCII letters included) is kept as written.
"""

from __future__ import annotations

_BREAK = (("*/", "* /"), ("/*", "/ *"), ("??", "? ?"))


def comment(text: str) -> str:
    """``text`` as it may stand inside a C block comment, on one line."""
    out = " ".join("".join(ch if ch.isprintable() or ch.isspace() else "?"
                           for ch in text).split())
    changed = True
    while changed:  # "*//*" and "???" need more than one pass
        before = out
        for bad, good in _BREAK:
            out = out.replace(bad, good)
        changed = out != before
    return out + "." if out.endswith("\\") else out
