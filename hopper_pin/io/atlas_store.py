"""The atlas's store: an SQLite database in the output folder that survives a kill.

``meta`` holds the fingerprint (robot, grid, solver settings, package version) and the run's
description as JSON; ``tasks`` one row per finished task; ``rows`` the task's table rows as
strict JSON. A task's rows and its ``tasks`` row are written in one transaction, so after a kill
a task is either wholly there or absent (and redone): nothing is lost or duplicated. One run
writes a folder at a time (an exclusive lock on ``atlas.lock``, released however the
run ends). Rows are data only (JSON numbers, strings, null); nothing in the file is ever
executed.
"""

from __future__ import annotations

import fcntl
import json
import sqlite3
import time
from collections.abc import Iterator
from pathlib import Path

from hopper_pin.errors import InputError
from hopper_pin.io.results import strict_json

FILENAME = "atlas.sqlite"
SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS tasks (task INTEGER PRIMARY KEY, seconds REAL NOT NULL, finished REAL NOT NULL);
CREATE TABLE IF NOT EXISTS rows (task INTEGER NOT NULL, seq INTEGER NOT NULL, data TEXT NOT NULL,
                                 PRIMARY KEY (task, seq));
"""


class AtlasStore:
    """The store of one atlas run at ``folder/atlas.sqlite``, opened for ``fingerprint``: a new
    store records it with ``meta``; an existing one must carry the same fingerprint."""

    def __init__(self, folder: str | Path, fingerprint: str, meta: dict | None = None) -> None:
        self.path = Path(folder) / FILENAME
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = open(self.path.with_suffix(".lock"), "w")  # noqa: SIM115 (held while open)
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise InputError(
                f"{self.path}: another hopper atlas is writing this folder; wait for it or use another --out"
            ) from None
        try:
            self._db = sqlite3.connect(self.path, timeout=30)
            self._db.executescript(SCHEMA)
            stored = self._db.execute("SELECT value FROM meta WHERE key = 'fingerprint'").fetchone()
        except sqlite3.DatabaseError as exc:
            self._lock.close()
            raise InputError(f"{self.path}: not an atlas store ({exc})") from None
        if stored is None:
            with self._db:
                self._db.execute("INSERT INTO meta VALUES ('fingerprint', ?)", (fingerprint,))
                self._db.execute("INSERT INTO meta VALUES ('run', ?)", (json.dumps(strict_json(meta or {})),))
        elif stored[0] != fingerprint:
            self.close()
            raise InputError(
                f"{self.path}: holds an atlas of another robot, grid, settings or version "
                f"(fingerprint {stored[0][:12]}, this run {fingerprint[:12]}); use another --out folder"
            )

    def close(self) -> None:
        self._db.close()
        self._lock.close()

    def __enter__(self) -> AtlasStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def meta(self) -> dict:
        (value,) = self._db.execute("SELECT value FROM meta WHERE key = 'run'").fetchone()
        return json.loads(value)

    def done(self) -> set[int]:
        """Indices of the finished tasks."""
        return {t for (t,) in self._db.execute("SELECT task FROM tasks")}

    def put(self, task: int, rows: list[dict], seconds: float = 0.0) -> None:
        """Store one finished task's rows (one transaction; a task stored twice is refused)."""
        with self._db:
            self._db.executemany(
                "INSERT INTO rows VALUES (?, ?, ?)",
                [(task, k, json.dumps(strict_json(r), allow_nan=False)) for k, r in enumerate(rows)],
            )
            self._db.execute("INSERT INTO tasks VALUES (?, ?, ?)", (task, float(seconds), time.time()))

    def rows(self) -> Iterator[dict]:
        """Every stored row, by task and then in the order the task produced them."""
        for (data,) in self._db.execute("SELECT data FROM rows ORDER BY task, seq"):
            yield json.loads(data)

    def count(self, kind: str = "cell", **flags: bool | None) -> int:
        """Rows of ``kind`` whose columns ``flags`` (such as ``passive=True``, or a body's
        ``periodic=True``; None: any) have those values."""
        query = "SELECT COUNT(*) FROM rows WHERE json_extract(data, '$.kind') = ?"
        args: tuple = (kind,)
        for name, value in flags.items():
            if not name.isidentifier():
                raise ValueError(f"count: {name!r} is no column name")
            if value is not None:
                query += f" AND json_extract(data, '$.{name}') = ?"
                args += (1 if value else 0,)
        return int(self._db.execute(query, args).fetchone()[0])
