"""Rich tables that never cut a value: identifiers and numbers fold or wrap, never "…".

Rich shortens a cell that does not fit with an ellipsis ("large_di…"), and a console that
writes to a file or pipe is 80 columns wide. Every table the CLI prints goes through
:func:`fold` (each column folds or wraps instead of cutting), and :func:`console` is wide
when the output is not a terminal, so piped tables keep one row per line.
"""

from __future__ import annotations
from grav_design.cli._common import console as user_console  # markup and emoji off

#: Width of a console that writes to a file or pipe (a terminal keeps its own width).
PIPE_WIDTH = 240


def console(stderr: bool = False):
    """A rich console: the terminal's width, or :data:`PIPE_WIDTH` columns for a file or pipe."""
    con = user_console(stderr=stderr)
    if not con.is_terminal:
        con = user_console(stderr=stderr, width=PIPE_WIDTH)
    return con


#: Widest first-column cell kept on one line (the first column holds the names one types).
NAME_WIDTH = 40


def fold(table):
    """The table with every column set to fold/wrap instead of cutting; returns it.

    The first column (names such as ``index_finger_extension``) is kept at least as wide as
    its longest cell (up to :data:`NAME_WIDTH`), so a name folds only in a very narrow terminal.
    """
    for k, col in enumerate(table.columns):
        col.overflow = "fold"
        col.no_wrap = False
        col.max_width = None
        if k == 0:
            cells = [len(str(c)) for c in getattr(col, "_cells", []) if isinstance(c, str)]
            if cells:
                col.min_width = max(col.min_width or 0, min(max(cells), NAME_WIDTH))
    return table
