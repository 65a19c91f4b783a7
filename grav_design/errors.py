"""The one exception type a user sees.

Every check on user input (files, specs, CLI values) raises :class:`GravError` with one
sentence that names the problem (the file, key, finger, joint, ...). The CLI prints that
sentence to stderr and exits with code 2; it never shows a traceback for a ``GravError``.
"""


class GravError(ValueError):
    """A problem with the user's input or request, described in one sentence."""
