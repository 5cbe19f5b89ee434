"""The one exception type for bad user input.

Every problem a user can fix (a missing file, an unknown key, a value outside its
range) is raised as an :class:`InputError` naming the file and the field, so that
the command line can print one line and exit with status 2 instead of a traceback.
"""


class InputError(ValueError):
    """Bad user input: ``source`` (a file or option), ``field`` and what was wrong."""

    def __init__(self, source, field, message):
        self.source = str(source)
        self.field = field
        where = f"{self.source}: {field}" if field else self.source
        super().__init__(f"{where}: {message}")
