"""One exception type for every mistake a user can fix; the CLI turns it into one line and exit code 2."""


class UserError(Exception):
    """Bad input (names, numbers, files, database URL): reported as one line, never as a traceback."""
