"""An append-only journal of finished tasks, so that a long campaign can stop and resume.

A campaign (a safety sweep over hundreds of courses, the Fig. 22 study) is a list of tasks
whose results are pure functions of the task and of the code that flies it. Each result is
appended to a JSON-lines file as it lands; a rerun with ``resume`` reads the results back and
flies only the tasks that are missing. The first line may hold a *header* (``{"journal":
key}``): what every result depends on besides its task (the options of the campaign, the
hash of the package's code), so that a journal written by a different campaign or a
different code is refused instead of mixed in.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Hashable, Iterable, Sequence
from concurrent.futures import Executor, Future, as_completed
from pathlib import Path
from typing import Any

from swarmpc.framework.analysis.results import json_ready
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.validation.executors import SerialExecutor


class Journal:
    """Results of a campaign keyed by task, mirrored to a JSON-lines file.

    Parameters
    ----------
    path
        The journal file (created with its folder).
    task_key
        The key of a result row (e.g. ``(row["family"], row["seed"], row["solver"])``).
    header
        What every result depends on besides its task; written as the first line and
        compared on resume. None: a journal without header (every line is a result).
    resume
        True: keep the results already in ``path`` (a missing file is an empty journal);
        False: start a new journal (an existing file is replaced).
    option
        The option named by the error of a refused journal (e.g. ``"--resume"``).

    Raises
    ------
    ConfigurationError
        Path ``option``: ``resume`` and the file's header differs from ``header`` (the
        differing fields are named), or a line other than a truncated last one is not JSON.
    """

    def __init__(
        self,
        path: str | Path,
        task_key: Callable[[dict[str, Any]], Hashable],
        header: dict[str, Any] | None = None,
        *,
        resume: bool = True,
        option: str = "--resume",
    ) -> None:
        self.path = Path(path)
        self._key = task_key
        self._rows: dict[Hashable, dict[str, Any]] = {}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        head = None if header is None else json.loads(json.dumps({"journal": header}))
        if resume and self.path.exists():
            lines = self.path.read_text(encoding="utf-8").splitlines()
            rows = self._parse(lines, option)
            if head is not None:
                found = rows.pop(0) if rows and "journal" in rows[0] else {"journal": {}}
                self._check(found["journal"], head["journal"], option)
            for row in rows:
                self._rows[self._key(row)] = row
            # a truncated last line (a campaign killed mid-write) is dropped from the file
            self.path.write_text(
                "".join(json.dumps(r) + "\n" for r in ([head] if head else []) + rows),
                encoding="utf-8",
            )
        else:
            self.path.write_text("" if head is None else json.dumps(head) + "\n", encoding="utf-8")

    def _parse(self, lines: list[str], option: str) -> list[dict[str, Any]]:
        rows = []
        for i, line in enumerate(lines):
            if not line.strip():
                continue
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                if i == len(lines) - 1:
                    break  # the last line of a campaign stopped while it was written
                raise ConfigurationError(
                    f"{self.path}: line {i + 1} is not JSON; the journal is damaged (remove "
                    "it to start again)",
                    option,
                ) from None
        return rows

    def _check(self, found: dict[str, Any], wanted: dict[str, Any], option: str) -> None:
        differ = sorted(k for k in {*found, *wanted} if found.get(k) != wanted.get(k))
        if differ:
            raise ConfigurationError(
                f"{self.path} was written by a different campaign (it differs in "
                f"{', '.join(differ)}); give another --out, or leave {option} out to start again",
                option,
            )

    def __contains__(self, key: Hashable) -> bool:
        return key in self._rows

    def __len__(self) -> int:
        return len(self._rows)

    def get(self, key: Hashable) -> dict[str, Any] | None:
        """The result of task ``key``, or None when it has not landed."""
        return self._rows.get(key)

    def rows(self) -> list[dict[str, Any]]:
        """Every result, in the order they landed."""
        return list(self._rows.values())

    def add(self, row: dict[str, Any]) -> dict[str, Any]:
        """Record ``row`` (one JSON line, flushed before returning) and return it as it reads
        back (:func:`~swarmpc.framework.analysis.results.json_ready`: numpy scalars as Python
        numbers, tuples as lists, non-finite floats as None), so that a campaign reports the
        same rows whether it ran at once or resumed."""
        text = json.dumps(json_ready(row))
        stored = json.loads(text)
        self._rows[self._key(stored)] = stored
        with self.path.open("a", encoding="utf-8") as fh:
            fh.write(text + "\n")
            fh.flush()
        return stored

    def missing(self, keys: Iterable[Hashable]) -> list[Hashable]:
        """The ``keys`` without a result, in their order."""
        return [k for k in keys if k not in self._rows]


def run_tasks(
    tasks: Sequence[tuple[Hashable, tuple[Any, ...]]],
    fn: Callable[..., dict[str, Any]],
    executor: Executor | None = None,
    *,
    journal: Journal | None = None,
    on_done: Callable[[dict[str, Any]], None] | None = None,
) -> dict[Hashable, dict[str, Any]]:
    """Run ``fn(*args)`` for every ``(key, args)`` of ``tasks`` on ``executor`` (None: one
    after the other in this process); returns the rows by key.

    A key already in ``journal`` is not run again (its row is read back); every new row is
    added to the journal as it lands and passed to ``on_done`` (in completion order: the
    progress of a command). What has landed is journalled before the next submission, so
    that with a serial executor (which runs a task in ``submit``) every row is kept as soon
    as it ends. A task that raises (an error of the campaign, not a result) raises here,
    after the rows before it were journalled.
    """
    ex = executor if executor is not None else SerialExecutor()
    rows: dict[Hashable, dict[str, Any]] = {}
    pending: dict[Future, Hashable] = {}

    def land(fut: Future) -> None:
        row = fut.result() if journal is None else journal.add(fut.result())
        rows[pending.pop(fut)] = row
        if on_done is not None:
            on_done(row)

    for key, args in tasks:
        if journal is not None and key in journal:
            rows[key] = journal.get(key)  # type: ignore[assignment]
            continue
        pending[ex.submit(fn, *args)] = key
        for fut in [f for f in pending if f.done()]:
            land(fut)
    for fut in as_completed(list(pending)):
        land(fut)
    return rows
