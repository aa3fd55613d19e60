"""CSV files of numbers (courses, powers, winds), read in bounded chunks.

`read_table` turns the bytes of a CSV file with a known header into float
columns.  The bytes are cut into chunks of about `CHUNK_BYTES` at line
ends; each chunk is decoded and parsed by numpy's C reader
(`numpy.loadtxt`) into the preallocated columns, and checked by the
caller (`on_chunk`) before the next one is read.  So memory is the
columns themselves (8 bytes a number) plus one chunk, whatever the file,
and a bad row stops the reading where it is: a file of 30 million
duplicate points fails at row 3 after one chunk, not after building 30
million rows.

A chunk that numpy cannot read, or that holds a number that is not finite,
is read again line by line by the standard library's `csv` module, which
finds the first bad row and says what is wrong with it (or reads the
rows numpy refuses although they are numbers: quoted fields, ``1_000``).
Blank lines are skipped, as are rows of empty cells; a row is named by the
1-based number of the file line it is on, as an editor shows it (CR, LF
and CRLF line ends alike).
"""
from __future__ import annotations

import csv
import math
import re
from typing import Callable

import numpy as np

from .errors import InputError
from .limits import MAX_CSV_LINE_BYTES

#: Bytes parsed at a time.
CHUNK_BYTES = 1 << 20
_LINE_END = re.compile(rb"[\r\n]")
_BLANK_LINE = re.compile(r"^[ \t]*$", re.M)
_SHOWN = 40  # characters of a bad cell a message shows


def _shown(text: str) -> str:
    text = text.strip()
    return text if len(text) <= _SHOWN else text[: _SHOWN - 3] + "..."


def _line_breaks(data) -> int:
    return data.count(b"\n") + data.count(b"\r") - data.count(b"\r\n")


def _chunks(data: bytes, path, what: str):
    """``(first line number, lines)`` of each chunk, as decoded text without line ends."""
    pos, line = 0, 1
    n = len(data)
    while pos < n:
        end = pos + CHUNK_BYTES
        if end >= n:
            end = n
        else:
            m = _LINE_END.search(data, end - 1, end + MAX_CSV_LINE_BYTES)
            if m is None:
                where = line + _line_breaks(data[pos:end])
                raise InputError(f"{path}: row {where}: not a CSV {what} (a line of more than "
                                 f"{MAX_CSV_LINE_BYTES} bytes)")
            end = m.end()
            if data[end - 1:end] == b"\r" and data[end:end + 1] == b"\n":
                end += 1
        raw = data[pos:end]
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(f"{path}: not UTF-8 text (byte {pos + exc.start})") from None
        text = text.replace("\r\n", "\n").replace("\r", "\n")
        if text.endswith("\n"):
            text = text[:-1]
        lines = text.split("\n")
        yield line, lines
        line += len(lines)
        pos = end


def _fast(lines: list[str], first: int, ncols: int):
    """The rows of `lines` by numpy, with their line numbers; None when numpy cannot or the values are odd."""
    joined = "\n".join(lines)
    if _BLANK_LINE.search(joined):
        numbered = [(first + i, s) for i, s in enumerate(lines) if s.strip()]
        if not numbered:
            return np.empty((0, ncols)), np.empty(0, dtype=np.int64)
        numbers = np.fromiter((k for k, _ in numbered), dtype=np.int64, count=len(numbered))
        lines = [s for _, s in numbered]
    else:
        numbers = None
    try:
        values = np.loadtxt(lines, delimiter=",", comments=None, ndmin=2, dtype=float)
    except ValueError:
        return None
    if values.shape != (len(lines), ncols) or not np.isfinite(values).all():
        return None
    if numbers is None:
        numbers = np.arange(first, first + len(lines), dtype=np.int64)
    return values, numbers


def _slow(lines: list[str], first: int, header: tuple[str, ...], path, what: str):
    """The rows of `lines` by the csv module: values and line numbers, or the first bad row's error."""
    rows, numbers = [], []
    reader = csv.reader(lines)
    while True:
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:  # a field over the csv module's size limit, ...
            raise InputError(f"{path}: row {first + reader.line_num - 1}: not a CSV {what} ({exc})") from None
        line = first + reader.line_num - 1
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise InputError(f"{path}: row {line}: expected {len(header)} columns, got {len(row)}")
        values = []
        for name, cell in zip(header, row):
            try:
                x = float(cell)
            except ValueError:
                raise InputError(f"{path}: row {line}: {name} {_shown(cell)!r} is not a number") from None
            if not math.isfinite(x):
                raise InputError(f"{path}: row {line}: {name} is {_shown(cell)!r}, not a finite number")
            values.append(x)
        rows.append(values)
        numbers.append(line)
    return np.array(rows, dtype=float).reshape(-1, len(header)), np.array(numbers, dtype=np.int64)


def _header(line: str, line_no: int, headers, path, lower: bool) -> tuple[str, ...]:
    try:
        cells = next(csv.reader([line]))
    except csv.Error as exc:
        raise InputError(f"{path}: row {line_no}: not a CSV file ({exc})") from None
    found = tuple(c.strip().lower() if lower else c.strip() for c in cells)
    if found in headers:
        return found
    shown = ",".join(found)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    expected = " nor ".join(repr(",".join(h)) for h in headers)
    if len(headers) == 1:
        raise InputError(f"{path}: row {line_no}: expected the header {expected}")
    raise InputError(f"{path}: row {line_no}: header {shown!r} is neither {expected}")


def read_table(data: bytes, path, headers: tuple[tuple[str, ...], ...], *, what: str, max_rows: int,
               lower: bool = False, stop_after_max: bool = False,
               on_chunk: Callable[[tuple, np.ndarray, np.ndarray], None] | None = None):
    """The header and the float columns of a CSV file of numbers.

    Parameters
    ----------
    data : bytes
        The file's bytes (`pacing.io.read_bytes`).
    path : str or Path
        Named in every message.
    headers : tuple of tuple of str
        The headers the file may have (its first non-blank line).
    what : str
        What the file is, for messages (``"course file"``).
    max_rows : int
        Most data rows.  Beyond: `InputError` naming the row, or, with
        `stop_after_max`, the first ``max_rows + 1`` rows are returned so
        that the caller can say "more than ...".
    lower : bool
        Compare the header in lower case.
    on_chunk : callable, optional
        ``on_chunk(header, values, lines)`` with the rows of each chunk, an
        ``(rows, columns)`` array and the rows' line numbers, the last row
        of the chunk before prepended (its line number too); it raises
        `InputError` to stop at a bad row.

    Returns
    -------
    header : tuple of str
    columns : list of numpy.ndarray
        One float array per column, one value per data row.

    Raises
    ------
    InputError
        Binary data, not UTF-8, no header, a bad header, a row that is not
        numbers, more than `max_rows` rows.
    """
    if b"\x00" in data:
        raise InputError(f"{path}: binary data, not a text {what}")
    if data[:3] == b"\xef\xbb\xbf":
        data = data[3:]
    header = None
    columns: list[np.ndarray] = []
    rows = 0
    last = None  # (values, line) of the last row so far
    for first, lines in _chunks(data, path, what):
        if header is None:
            for k, line in enumerate(lines):
                if line.strip() and any(c.strip() for c in line.split(",")):
                    header = _header(line, first + k, headers, path, lower)
                    lines, first = lines[k + 1:], first + k + 1
                    capacity = min(_line_breaks(data) + 1, max_rows + 1)
                    columns = [np.empty(capacity) for _ in header]
                    break
            else:
                continue
        parsed = _fast(lines, first, len(header)) or _slow(lines, first, header, path, what)
        values, numbers = parsed
        if not len(values):
            continue
        if rows + len(values) > max_rows:
            if not stop_after_max:
                raise InputError(f"{path}: row {int(numbers[max_rows - rows])}: more than {max_rows:,} rows "
                                 f"of numbers in a {what}")
            values, numbers = values[: max_rows + 1 - rows], numbers[: max_rows + 1 - rows]
        if on_chunk is not None:
            if last is not None:
                on_chunk(header, np.vstack([last[0], values]), np.concatenate([[last[1]], numbers]))
            else:
                on_chunk(header, values, numbers)
        for j, col in enumerate(columns):
            col[rows:rows + len(values)] = values[:, j]
        rows += len(values)
        last = (values[-1:], int(numbers[-1]))
        if rows > max_rows:
            break
    if header is None:
        return None, []
    return header, [col[:rows] for col in columns]
