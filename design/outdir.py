"""Claim an output location before the work starts: one rule for every job that writes ``--out``.

:func:`prepare_output_dir` creates a directory (and its parents), proves it can
be written by creating and removing a file in it (mode bits alone say nothing
when running as root or on a read-only file system), and refuses to overwrite
files a job owns unless ``force``.  :func:`prepare_output_file` does the same for
a single output file.  Every refusal is an
:class:`~dsclab.design.errors.OutputError`: one line naming the path and what is
wrong, which the command line reports with exit status 2.  Call them *before*
the expensive part of a job, so a bad ``--out`` costs nothing.

Examples
--------
>>> import tempfile
>>> with tempfile.TemporaryDirectory() as d:
...     out = prepare_output_dir(Path(d) / 'run' / 'a', owned=('report.html',))
...     _ = (out / 'report.html').write_text('<p>')
...     try:
...         prepare_output_dir(out, owned=('report.html',), what='a report')
...     except OutputError as exc:
...         print(exc.problem)
...     prepare_output_dir(out, owned=('report.html',), force=True) == out
already holds a report (report.html); --force overwrites it
True
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Sequence

from .errors import OutputError

__all__ = ["prepare_output_dir", "prepare_output_file", "OutputError"]


def _reason(exc: OSError) -> str:
    """The operating system's words for ``exc``, lower-case and without the path."""
    text = exc.strerror or type(exc).__name__
    return text[:1].lower() + text[1:]


def _file_ancestor(path: Path) -> Path | None:
    """The nearest existing ancestor of ``path`` that is not a directory, if any."""
    for parent in path.parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def _probe(path: Path) -> None:
    """Create and remove a file in the directory ``path``; OutputError when that is refused."""
    try:
        fd, name = tempfile.mkstemp(prefix=".dsclab-write-test-", dir=path)
    except OSError as exc:
        raise OutputError(path, f"is not writable ({_reason(exc)})") from None
    os.close(fd)
    try:
        os.unlink(name)
    except OSError:  # pragma: no cover (created but not removable: leave it, still writable)
        pass


def prepare_output_dir(path: str | Path, *, force: bool = False, owned: Sequence[str] = (),
                       what: str = "outputs") -> Path:
    """Create the output directory ``path`` if needed and check that a job can write there.

    Parameters
    ----------
    path
        The directory (``--out``); missing parents are created.
    force
        Allow files named in ``owned`` to be overwritten.
    owned
        Names (relative to ``path``) of the files the job writes; when any exists
        and ``force`` is false, the directory is refused.
    what
        What those files are, for the message (``'a report'``).

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`, now an existing, writable directory.

    Raises
    ------
    OutputError
        ``path`` is a file; a parent is a file; it cannot be created (permissions,
        a read-only file system); it cannot be written; or it holds one of
        ``owned`` and ``force`` is false.  The message is one line.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = Path(d) / 'f'
    ...     _ = f.write_text('x')
    ...     for p in (f, f / 'sub'):
    ...         try:
    ...             prepare_output_dir(p)
    ...         except OutputError as exc:
    ...             print(exc.problem)
    is a file, not a directory
    cannot be created: f is a file
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(path, "is a file, not a directory")
    if not path.is_dir():
        blocker = _file_ancestor(path)
        if blocker is not None:
            raise OutputError(path, f"cannot be created: {blocker.name} is a file")
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(path, f"cannot be created ({_reason(exc)})") from None
    _probe(path)
    present = [name for name in owned if (path / name).exists()]
    if present and not force:
        raise OutputError(path, f"already holds {what} ({', '.join(present)}); "
                                "--force overwrites it")
    return path


def prepare_output_file(path: str | Path) -> Path:
    """Check that the file ``path`` can be written: its directory is claimed, it is not a directory.

    Parameters
    ----------
    path
        The output file; missing parent directories are created.

    Returns
    -------
    Path

    Raises
    ------
    OutputError
        ``path`` is a directory, or its directory cannot be used
        (see :func:`prepare_output_dir`).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     try:
    ...         prepare_output_file(d)
    ...     except OutputError as exc:
    ...         print(exc.problem)
    ...     prepare_output_file(Path(d) / 'a' / 'x.json').parent.is_dir()
    is a directory, not a file
    True
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(path, "is a directory, not a file")
    try:
        prepare_output_dir(path.parent)
    except OutputError as exc:
        raise OutputError(path, f"cannot be created: {exc.path} {exc.problem}") from None
    return path
