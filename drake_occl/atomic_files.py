"""Writing result files so that a crash or Ctrl-C never leaves half a file behind."""

import errno
import os
import tempfile
from pathlib import Path


def write_atomic(path, data):
    """Writes ``data`` (str or bytes) to ``path`` through a temporary file and a rename."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a folder, not a file", str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a result file is not
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def unwritable_reason(path) -> str | None:
    """Why ``write_atomic(path, ...)`` would fail, or None: checked before a long
    run, so that an output that cannot be written is refused up front.

    Creates (and removes) a temporary file in the nearest existing folder above
    ``path``, which is where write_atomic would create its folders and file.
    """
    path = Path(path)
    if path.is_dir():
        return "is a folder, not a file"
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        return f"'{folder}' is not a folder"
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".drake-occl-check.", suffix=".tmp")
    except OSError as error:
        return f"cannot write in '{folder}': {error.strerror}"
    os.close(fd)
    os.unlink(tmp)
    return None
