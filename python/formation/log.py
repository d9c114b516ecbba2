"""A controller's log lines with a level: ``formation.log.info("…")`` writes ``info: …`` to
standard error, which the launcher shows as ``agent 2: info: …``, keeps in the run folder's
``logs/agent-2.log`` and records in ``run.mcap``'s ``/log`` with the level (``debug``, ``info``,
``warning``, ``error``). A line without a level word counts as info on standard output and as a
warning on standard error."""

import sys


def _line(level: str, message: str) -> None:
    print(f"{level}: {message}", file=sys.stderr, flush=True)


def debug(message: str) -> None:
    _line("debug", message)


def info(message: str) -> None:
    _line("info", message)


def warning(message: str) -> None:
    _line("warning", message)


def error(message: str) -> None:
    _line("error", message)
