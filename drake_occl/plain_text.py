"""Names shown to people as plain text, never as control sequences, table cells or markup.

Names reach the terminal from users' files (cameras, scenarios, poses, regions), from
model files and from the command line (file names). The YAML files refuse control
characters at load (yaml_files.py); everything printed still passes :func:`escaped`
or :func:`terminal_text`, so that no name can end a table row, move the cursor or
retitle the terminal, and markdown cells escape ``|``. Pictures draw text with
``PLAIN_TEXT_RC``: a ``$`` in a name is a dollar sign, not matplotlib mathtext.
"""

# matplotlib settings under which every text artist is drawn as it is written.
PLAIN_TEXT_RC = {"text.parse_math": False, "text.usetex": False}


def escaped(text) -> str:
    """``text`` with every character that is not printable (control characters,
    lone surrogates, format characters such as bidirectional overrides, line and
    paragraph separators) written as its Python escape: ``\\n``, ``\\x1b``, ``\\u202e``."""
    text = str(text)
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                   for c in text)


def terminal_text(text) -> str:
    """Lines for a terminal: each line of ``text`` :func:`escaped`, the line breaks kept."""
    return "\n".join(escaped(line) for line in str(text).split("\n"))


def markdown_cell(text) -> str:
    """A markdown table cell: :func:`escaped`, with ``|`` (a column break) as ``\\|``."""
    return escaped(text).replace("|", "\\|")
