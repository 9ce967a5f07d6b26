"""Errors meant for people: the CLI prints their message as one line and exits 2."""


class SureGripError(Exception):
    """A problem the operator can fix; the message names the file, field, device or port and what to do."""


class InputError(SureGripError):
    """Bad input data: a file, an array or a parameter that cannot be used as given."""
