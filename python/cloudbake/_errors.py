"""The exceptions of the cloudbake package.

Each carries the message the command-line programs print after ``cloudbake: `` and the exit
code they would return (docs/FORMATS.md, "Exit codes"); an InputError also the parts of its
message: the file, line and column, the JSON pointer, and what was found and expected.
"""
__all__ = ["CloudbakeError", "InputError", "LimitError", "OutputError", "from_cli"]

_compiled = None


def _patterns():
    """(located, pointer, found): compiled on the first error, so that `import cloudbake` does
    not pay for importing `re` (a tenth of Python's own start-up)."""
    global _compiled
    if _compiled is not None:
        return _compiled
    import re
    # "file:line:col: /pointer: detail" (json.h: every located error has this form; the
    # pointer may be absent), or "--flag: detail" / plain text.
    _compiled = (re.compile(r"^(?P<file>.*?):(?P<line>\d+):(?P<column>\d+): (?:(?P<pointer>/[^ ]*): )?(?P<detail>.*)$", re.S),
                 re.compile(r"^(?P<pointer>/[^ ]*): (?P<detail>.*)$", re.S),
                 re.compile(r"found (?P<found>.*?), expected (?P<expected>.*)$", re.S))
    return _compiled


class CloudbakeError(Exception):
    """Base of cloudbake's errors: ``exit_code`` is what the CLI would exit with."""

    exit_code = 1

    def __init__(self, message):
        super().__init__(message)
        self.message = message


class InputError(CloudbakeError, ValueError):
    """A bad template, scene, option or unreadable input file (CLI exit 2 or 3).

    Attributes (None where the message has no such part): ``file``, ``line``, ``column``,
    ``pointer`` (the JSON pointer of the value), ``found``, ``expected``, and ``detail``
    (the message after the location).
    """

    exit_code = 2

    def __init__(self, message):
        super().__init__(message)
        self.file = self.line = self.column = self.pointer = self.found = self.expected = None
        self.detail = message
        located, pointer, found = _patterns()
        m = located.match(message)
        if m:
            self.file = m.group("file")
            self.line = int(m.group("line"))
            self.column = int(m.group("column"))
            self.pointer = m.group("pointer")
            self.detail = m.group("detail")
        else:
            m = pointer.match(message)
            if m:
                self.pointer, self.detail = m.group("pointer"), m.group("detail")
        f = found.search(self.detail)
        if f:
            self.found, self.expected = f.group("found"), f.group("expected")


class LimitError(CloudbakeError, MemoryError):
    """A refused resource limit: a bake estimated past ``max_voxels`` or the memory (CLI exit 4)."""

    exit_code = 4


class OutputError(CloudbakeError, OSError):
    """An output that could not be written (CLI exit 5); nothing partial is left behind."""

    exit_code = 5


_BY_CODE = {2: InputError, 3: InputError, 4: LimitError, 5: OutputError}

# The name a dict's JSON text is parsed under (module/bake.cpp).
DICT_NAME = "<dict>"


def from_cli(code, message):
    """The exception for a cloudbake::Error of exit code ``code``."""
    if message.startswith(DICT_NAME + ":"):
        # A dict has no file: its line and column would point into JSON text the caller
        # never saw, so only the pointer and what was wrong remain.
        m = _patterns()[0].match(message)
        if m:
            message = (m.group("pointer") + ": " if m.group("pointer") else "") + m.group("detail")
    # One argument only: OSError reads two as (errno, strerror).
    error = _BY_CODE.get(code, CloudbakeError)(message)
    error.exit_code = code
    return error
