"""Shared CLI plumbing: one-sentence errors with exit code 2, JSON output, progress bars."""

from __future__ import annotations

import errno
import json
from typing import Any, Callable, Iterable, Iterator, TypeVar

import typer

try:  # typer >= 0.29 vendors click as typer._click; older versions use the click package
    from typer._click.exceptions import ClickException
except ImportError:  # pragma: no cover
    from click.exceptions import ClickException  # type: ignore[assignment]  # the same class, from the click package

from grav_design.errors import GravError, bound_message, quote
from grav_design.jsonable import json_default

T = TypeVar("T")

EXIT_BAD_INPUT = 2


def fail(message: str) -> None:
    """Print one sentence to stderr and exit with code 2."""
    typer.echo(f"error: {bound_message(message)}", err=True)
    raise typer.Exit(EXIT_BAD_INPUT)


def _sentence_from(exc: BaseException) -> str | None:
    """Turn known user-facing exceptions into one sentence; None for programming errors."""
    if isinstance(exc, GravError):
        return str(exc)
    from pydantic import ValidationError  # a dependency, imported lazily; its ValidationError becomes one sentence

    if isinstance(exc, ValidationError):
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err.get("loc", ())) or "input"
        return f"invalid value for '{loc}': {err.get('msg', 'invalid')}."
    if isinstance(exc, FileNotFoundError):
        return f"file not found: {exc.filename or exc}."
    if isinstance(exc, IsADirectoryError):
        return f"expected a file but got a folder: {exc.filename or exc}."
    if isinstance(exc, PermissionError):
        return f"permission denied: {exc.filename or exc}."
    if isinstance(exc, (NotADirectoryError, FileExistsError)):  # e.g. --out a/b.json where a is a file
        return f"{_file_in_the_way(exc.filename)} is a file, not a folder, so nothing can be written inside it."
    from grav_design.io.atomic import FULL_ERRNOS, full_sentence  # lazy: error path only; keeps CLI start-up fast

    if isinstance(exc, OSError) and exc.errno in FULL_ERRNOS:  # disk full, quota, ulimit -f: one sentence
        return full_sentence(exc.filename, exc)
    if isinstance(exc, OSError) and exc.errno == errno.EROFS:
        return f"cannot write {exc.filename or 'the output'}: {(exc.strerror or 'read-only file system').lower()}."
    if isinstance(exc, MemoryError):
        return "out of memory: the input asks for more memory than this machine has (see the size limits in docs/file-formats.md)."
    return None


def _file_in_the_way(filename: Any) -> str:
    """The first existing non-folder on the way to ``filename`` (or ``filename`` itself)."""
    from pathlib import Path

    if not filename:
        return "a part of the output path"
    p = Path(filename)
    for part in reversed((p, *p.parents)):
        if part.exists() and not part.is_dir():
            return str(part)
    return str(p)


def _finite_numbers(command: Any) -> None:
    """Make every parameter of ``command`` (and its sub-commands) refuse NaN and infinity:
    click's float type accepts ``nan``, ``inf`` and ``1e999``, which no option here means."""
    import math

    for param in getattr(command, "params", []):
        if getattr(param, "_finite_checked", False):
            continue
        inner = param.process_value

        def process(ctx: Any, value: Any, _inner: Any = inner, _param: Any = param) -> Any:
            out = _inner(ctx, value)
            items = out if isinstance(out, (list, tuple)) else (out,)
            if any(isinstance(v, float) and not math.isfinite(v) for v in items):
                name = (getattr(_param, "opts", None) or [getattr(_param, "name", "a value")])[0]
                raise GravError(f"{name} must be a finite number, got {quote(value)}.")
            return out

        param.process_value = process
        param._finite_checked = True
    for sub in getattr(command, "commands", {}).values():
        _finite_numbers(sub)


def run_app(app: typer.Typer, argv: list[str]) -> int:
    """Run a Typer app, mapping user errors to one sentence on stderr and exit code 2."""
    command = typer.main.get_command(app)
    _finite_numbers(command)
    import warnings

    plain = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):  # the library's own warnings: one line
        if getattr(category, "__module__", "").startswith("grav_design"):
            typer.echo(f"warning: {bound_message(message)}", err=True)
        else:
            plain(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        rv = command.main(args=argv, prog_name="grav-design", standalone_mode=False)
        # with standalone_mode=False click returns typer.Exit's code instead of raising it
        return rv if isinstance(rv, int) else 0
    except typer.Exit as exc:
        return int(getattr(exc, "exit_code", 0) or 0)
    except typer.Abort:
        typer.echo("aborted.", err=True)
        return 130
    except ClickException as exc:  # usage errors: unknown command/option, bad option value
        if type(exc).__name__ == "NoArgsIsHelpError":  # a group without its command: the help, as --help prints it
            typer.echo(exc.format_message())  # the plain help (TYPER_USE_RICH=0); empty when rich printed it
            return EXIT_BAD_INPUT
        # one sentence, like every other bad input (click's own would print usage lines too)
        msg = " ".join(exc.format_message().split()).rstrip(".")
        ctx = getattr(exc, "ctx", None)
        path = getattr(ctx, "command_path", None) if ctx is not None else None
        if path and msg.endswith("?"):
            msg = f"{msg} (see '{path} --help')"
        elif path:
            msg = f"{msg}; see '{path} --help'"
        typer.echo(f"error: {bound_message(msg)}.", err=True)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        typer.echo("interrupted; finished outputs are kept, unfinished ones were not written.", err=True)
        return 130
    except BaseException as exc:  # noqa: BLE001 - the one place user errors are turned into sentences
        sentence = _sentence_from(exc)
        if sentence is None:
            raise
        typer.echo(f"error: {bound_message(sentence)}", err=True)
        return EXIT_BAD_INPUT
    finally:
        warnings.showwarning = plain


def console(stderr: bool = False, **kwargs: Any):
    """The rich console every command prints with: user text (widget, hand, object and file
    names, paths) is never read as markup (``[bold]``, ``[/x]``) or emoji codes (``:x:``).

    Styled output passes ``style=`` or :class:`rich.text.Text` objects instead of markup.
    """
    from grav_design.cli._tables import plain_console

    return plain_console(stderr=stderr, **kwargs)


def styled(*parts: Any):
    """A :class:`rich.text.Text` from plain strings and ``(text, style)`` pairs (no markup read)."""
    from rich.text import Text

    return Text.assemble(*[(str(p[0]), p[1]) if isinstance(p, tuple) else str(p) for p in parts])


def print_json(data: Any) -> None:
    """Print ``data`` as indented JSON to stdout (numpy scalars and arrays allowed)."""
    typer.echo(json.dumps(data, indent=2, default=json_default))


def progress(iterable: Iterable[T], total: int | None = None, description: str = "working") -> Iterator[T]:
    """Iterate with a rich progress bar on stderr (hidden when stderr is not a terminal)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    err = console(stderr=True)
    with Progress(
        TextColumn("{task.description}", markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=err,
        transient=not err.is_terminal,
        disable=not err.is_terminal,
    ) as bar:
        task = bar.add_task(description, total=total)
        for item in iterable:
            yield item
            bar.advance(task)


def progress_callback(description: str = "working") -> tuple[Callable[[int, int], None], Callable[[], None]]:
    """A ``(callback(done, total), close())`` pair driving one rich progress bar on stderr.

    Library functions that do long work accept ``progress=callback``; the CLI passes this one.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    err = console(stderr=True)
    bar = Progress(
        TextColumn("{task.description}", markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=err,
        disable=not err.is_terminal,
    )
    bar.start()
    task = bar.add_task(description, total=None)

    def update(done: int, total: int) -> None:
        bar.update(task, completed=done, total=total)

    def close() -> None:
        bar.stop()

    return update, close
