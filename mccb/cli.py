"""The ``mccb`` command line: one parser style, one error format, one exit policy.

Every command is a module with ``HELP`` (one line), optionally ``DESCRIPTION``,
``add_arguments(parser)`` and ``run(args) -> int``. The core's own commands are
listed in :data:`CORE_COMMANDS`; other packages contribute theirs through the
entry-point group :data:`ENTRY_POINT_GROUP`, named by their words joined with
dots (``"group.cmd" = "pkg.commands.cmd"`` makes ``mccb group cmd``), so the
core never names nor imports them. Only the chosen command's module builds its
arguments, so one command never imports what another needs.

Exit codes, for every command:

=======  ==============================================================
0        done, and the task passed
1        the command ran and the task failed (its report says why)
2        bad input or environment: one line ``mccb COMMAND: error: ...``
130      interrupted (Ctrl-C): one line, the run's partial outputs removed
128 + N  ended by signal N (143 SIGTERM: ``kill``, ``timeout``, a cancelled CI job;
         129 SIGHUP: a closed terminal): the same clean-up and one line as Ctrl-C
=======  ==============================================================

The signals are handled from the first line of :func:`main` on (:mod:`mccb.signals`), before
the numerical libraries load: they unwind the command like Ctrl-C, so the workers are stopped,
the output folder's lock released and its partial and temporary files removed.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import mccb
from mccb import signals
from mccb.exceptions import Interrupted, MCCBError, UsageError

__all__ = ["main", "Parser", "UsageError", "CORE_COMMANDS", "ENTRY_POINT_GROUP", "commands", "echo"]

#: Entry-point group through which packages add commands.
ENTRY_POINT_GROUP = "mccb.commands"
#: Commands of the core: words -> module.
CORE_COMMANDS = {("evaluate",): "mccb.commands.evaluate", ("reproduce",): "mccb.commands.reproduce"}

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class Parser(argparse.ArgumentParser):
    """The one parser style: errors raise :class:`UsageError`; comma lists may start with ``-``.

    argparse reads ``--via-nodes -1,64`` as two options; options created with
    ``dash_values=True`` (see :mod:`mccb.commands.options`) take such a value as theirs.
    """

    def error(self, message: str):  # type: ignore[override]
        raise UsageError(self.prog, message)

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        if args is not None:
            args = self._join_dash_values(list(args))
        return super().parse_known_args(args, namespace)

    def _join_dash_values(self, args: list[str]) -> list[str]:
        dashed = {s for a in self._actions if getattr(a, "dash_values", False) for s in a.option_strings}
        if not dashed:
            return args
        known = set(self._option_string_actions)
        out, i = [], 0
        while i < len(args):
            a = args[i]
            if a in dashed and i + 1 < len(args) and args[i + 1].startswith("-") and args[i + 1] not in known:
                out.append(f"{a}={args[i + 1]}")
                i += 2
                continue
            out.append(a)
            i += 1
        return out


@dataclass(frozen=True)
class Command:
    words: tuple[str, ...]
    load: Callable[[], Any]  # returns the command module


def commands() -> dict[tuple[str, ...], Command]:
    """Every command: the core's and those contributed through :data:`ENTRY_POINT_GROUP`."""
    from importlib import metadata  # 30 ms: after the signal handlers (mccb.signals)

    found = {w: Command(w, (lambda m=m: importlib.import_module(m))) for w, m in CORE_COMMANDS.items()}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        words = tuple(ep.name.split("."))
        found.setdefault(words, Command(words, ep.load))
    return dict(sorted(found.items()))


def _version() -> str:
    return mccb.__version__


def echo(text: str = "", file=None) -> None:
    """Print, ignoring a closed pipe (``mccb COMMAND ... | head``): the exit code still tells the outcome."""
    try:
        print(text, file=file or sys.stdout, flush=True)
    except BrokenPipeError:
        sys.stdout = open(os.devnull, "w")


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def _selected(argv: Sequence[str], table: dict[tuple[str, ...], Command]) -> tuple[str, ...]:
    """The longest prefix of ``argv`` that is a command or a group of commands."""
    words: tuple[str, ...] = ()
    for token in argv:
        candidate = (*words, token)
        if any(w[:len(candidate)] == candidate for w in table):
            words = candidate
        else:
            break
    return words


def build_parser(table: dict[tuple[str, ...], Command], selected: tuple[str, ...] = ()) -> Parser:
    """The parser tree; only the ``selected`` command's module adds its arguments."""
    top = Parser(prog="mccb", description="Multi-Coordinate Cost Balancing: learn point-to-point skills "
                 "from demonstrations.", epilog="Exit codes: 0 done and passed, 1 the task failed, "
                 "2 bad input or environment, 130 interrupted. See mccb COMMAND --help.")
    top.add_argument("--version", action="version", version=f"mccb {_version()}")
    groups: dict[tuple[str, ...], Any] = {}
    parsers: dict[tuple[str, ...], Parser] = {(): top}

    def subparsers_of(prefix: tuple[str, ...]):
        if prefix not in groups:
            groups[prefix] = parsers[prefix].add_subparsers(dest="_words_" + str(len(prefix)),
                                                            metavar="COMMAND", parser_class=Parser)
        return groups[prefix]

    for words, cmd in table.items():
        for depth in range(1, len(words) + 1):
            prefix, here = words[:depth - 1], words[:depth]
            if here in parsers:
                continue
            leaf = depth == len(words)
            module = cmd.load() if leaf and here == selected else None
            if leaf:
                help_text = getattr(module, "HELP", None) if module else None
                if help_text is None and selected[:len(here)] != here:
                    help_text = _help_of(cmd)
            else:
                subs = sorted(w[depth] for w in table if w[:depth] == here and len(w) > depth)
                help_text = f"{' '.join(here)} commands: {', '.join(subs)}"
            p = subparsers_of(prefix).add_parser(
                here[-1], help=help_text, description=getattr(module, "DESCRIPTION", help_text))
            parsers[here] = p
            if module is not None:
                module.add_arguments(p)
                p.set_defaults(_run=module.run, _prog=p.prog)
    return top


def _help_of(cmd: Command) -> str | None:
    try:
        return getattr(cmd.load(), "HELP", None)
    except Exception:  # a broken plugin must not break `mccb --help`
        return None


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``mccb`` with ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    Every command runs with numerical libraries (BLAS, OpenMP) at one thread, as in every
    worker process (:mod:`mccb.parallel`): the same numbers, and no oversubscription, on a
    busy machine. SIGINT, SIGTERM and SIGHUP unwind it (:mod:`mccb.signals`).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    prog = "mccb"
    with signals.unwinding():
        try:
            table = commands()
            prog = " ".join(("mccb", *_selected(argv, table)))
            from mccb.threads import single_threaded  # deferred: numpy and threadpoolctl load after the handlers

            with single_threaded():
                return _dispatch(argv, table, prog)
        except BaseException as exc:  # noqa: B902 - every outcome becomes an exit code
            try:
                return _report(prog, exc)
            except KeyboardInterrupt as again:  # a signal while reporting the first outcome
                return _report(prog, again)


def _dispatch(argv: list[str], table: dict[tuple[str, ...], Command], prog: str) -> int:
    selected = _selected(argv, table)
    try:
        parser = build_parser(table, selected if selected in table else ())
        if not argv:
            parser.print_help()
            return EXIT_OK
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0)
    signals.check()  # a signal that a library swallowed while the command's modules loaded
    run = getattr(args, "_run", None)
    if run is None:  # a group without its command
        words = ", ".join(sorted({w[len(selected)] for w in table if w[:len(selected)] == selected
                                  and len(w) > len(selected)}))
        raise UsageError(prog, f"choose a command: {words}")
    return int(run(args))


def _report(prog: str, exc: BaseException) -> int:
    """The one line and the exit code of a command that raised ``exc`` (re-raised if it is a bug)."""
    signum = exc.signum if isinstance(exc, Interrupted) else signals.received()
    if isinstance(exc, KeyboardInterrupt) or signum is not None:
        # a signal: also when a worker it killed first made the pool fail with another error
        signum = signal.SIGINT if signum is None else signum
        how = "interrupted" if signum == signal.SIGINT else f"interrupted by {signals.signal_name(signum)}"
        echo(f"{prog}: {how}; the partial outputs were removed", file=sys.stderr)
        return signals.exit_code(signum)
    if isinstance(exc, UsageError):
        echo(f"{exc.prog}: error: {_one_line(exc)} (see {exc.prog} --help)", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(exc, MCCBError):
        echo(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(exc, MemoryError):  # an allocation no budget check foresaw: still one line
        echo(f"{prog}: error: out of memory ({_one_line(exc)}); the partial outputs were removed", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(exc, OSError):  # the environment: a full disk, a folder made read-only during the run, ...
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        echo(f"{prog}: error: {exc.strerror or _one_line(exc)}{where}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(exc, SystemExit):  # sys.exit(code) in a command
        code = exc.code
        return EXIT_OK if code is None else code if type(code) is int else EXIT_FAILED
    raise exc  # a bug in mccb: its traceback is what a report needs


def entry() -> None:
    """The ``mccb`` console script (and ``python -m mccb.cli``): :func:`main`, then the process exits.

    After a signal the outputs are already removed and the line printed, so the process ends at
    once (``os._exit``, after flushing) rather than in the interpreter's shutdown, which joins every
    thread a library left behind: CI once saw an interrupted run print its line and then not end
    within 120 s, a worker pool's management thread being the likely holder (not reproduced here).
    """
    code = main()
    if signals.received() is not None:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    entry()
