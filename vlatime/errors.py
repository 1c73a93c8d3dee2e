"""The one error type that reaches users.

Anything raised as `VlatimeError` is bad input or an unusable environment: the
CLI prints its message on one line and exits with code 2. Everything else is a
bug and keeps its traceback.
"""


class VlatimeError(Exception):
    """A problem the user can fix: the message names it in one line."""
