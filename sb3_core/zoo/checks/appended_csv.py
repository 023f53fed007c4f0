"""The CSV files that the result checks (split_check, latent_probe, action_check, floors) append to.

Each check measures only what its output file does not hold yet, so an interrupted or extended check keeps its
rows and adds the missing ones.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any


@contextmanager
def appended_rows(
    path: Path,
    columns: Sequence[str],
    key: Sequence[str],
) -> Iterator[tuple[set[tuple[str, ...]], Callable[[dict[str, Any]], None]]]:
    """Open ``path`` to append rows of ``columns``, writing the header if the file is new.

    :param path: the CSV file.
    :param columns: its columns, in order.
    :param key: the columns that name one measurement.
    :return: the ``key`` values (as strings) of the rows already in the file, and a function that writes one row
        and flushes it, so that a check killed midway keeps every row it measured.
    :raises ValueError: the file exists with other columns.
    """
    done: set[tuple[str, ...]] = set()
    new_file = not path.is_file()
    if not new_file:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            if tuple(reader.fieldnames or ()) != tuple(columns):
                # Rows of other columns appended under this header would be read back under the wrong names.
                raise ValueError(
                    f"{path}: its columns ({', '.join(reader.fieldnames or ())}) are not this check's "
                    f"({', '.join(columns)}): write to a new file"
                )
            done = {tuple(row[name] for name in key) for row in reader}
    with open(path, "a", newline="") as out:
        writer = csv.DictWriter(out, fieldnames=columns)
        if new_file:
            writer.writeheader()

        def write(row: dict[str, Any]) -> None:
            writer.writerow(row)
            out.flush()

        yield done, write
