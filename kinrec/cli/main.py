"""``kinrec`` entry point: wires the sub-commands (one module each) and maps errors to exit codes.

Exit codes: 0 ok; 1 nothing recognised / evaluation below a requested bar; 2 usage or input error;
3 internal error (a bug: one line, ``--debug`` shows the traceback); 130 interrupted. A crash is
never exit 1, so that scripts can tell it from "nothing recognised". Every error is one stderr line.
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings

import typer
from typer import _click as click

from kinrec import __version__
from kinrec.cli.options import refresh_method_help
from kinrec.errors import KinrecError

app = typer.Typer(
    name="kinrec",
    help="Learn household objects from RGB-D views, then find and name them on a table.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

_debug = False


def _version(value: bool) -> None:
    if value:
        typer.echo(f"kinrec {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    debug: bool = typer.Option(False, "--debug", help="Show full tracebacks on errors."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
) -> None:
    global _debug
    _debug = debug


def _help(doc: str | None) -> str:
    """A module docstring as help text: paragraphs kept, the lines inside each joined (rich re-wraps)."""
    paras = [" ".join(line.strip() for line in p.splitlines()) for p in (doc or "").strip().split("\n\n")]
    return "\n\n".join(paras)


def _register() -> None:
    # Imported here so `kinrec --help` stays fast and each command owns its module.
    from kinrec.cli import capture, db, describe, evaluate, recognize, render, segment, train

    app.command("segment", help=_help(segment.__doc__))(segment.command)
    app.command("describe", help=_help(describe.__doc__))(describe.command)
    app.command("train", help=_help(train.__doc__))(train.command)
    app.command("recognize", help=_help(recognize.__doc__))(recognize.command)
    app.command("evaluate", help=_help(evaluate.__doc__))(evaluate.command)
    app.command("capture", help=_help(capture.__doc__))(capture.command)
    app.add_typer(db.app, name="db", help=_help(db.__doc__))
    app.command("render", help=_help(render.__doc__))(render.command)


_register()


INTERNAL_ERROR = 3  # exit code of an unexpected exception: a bug, not the user's input


def _one_line(text: object) -> str:
    """A message on one line: a newline (e.g. inside a file name) is shown escaped, as ``\\n``."""
    return str(text).replace("\r", "\\r").replace("\n", "\\n")


def _usage_line(exc: click.exceptions.UsageError) -> str:
    """click's usage error as one line (its own output is a multi-line box)."""
    where = f" (see `{exc.ctx.command_path} --help`)" if exc.ctx is not None else ""
    return f"kinrec: error: {_one_line(exc.format_message())}{where}"


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    from kinrec.cli.console import warn

    warn(_one_line(message))


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns (and, as a script, exits with) the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    warnings.showwarning = _show_warning  # library warnings (e.g. default intrinsics) as one line
    debug = "--debug" in argv
    if "--help" in argv or "-h" in argv:
        refresh_method_help()
    try:
        rc = app(args=argv, prog_name="kinrec", standalone_mode=False)
    except KinrecError as exc:
        if _debug or debug:
            raise
        typer.echo(f"kinrec: error: {_one_line(exc)}", err=True)
        rc = exc.exit_code
    except click.exceptions.NoArgsIsHelpError as exc:  # `kinrec db`: the help is the answer
        exc.show()
        rc = 2
    except click.exceptions.UsageError as exc:
        typer.echo(_usage_line(exc), err=True)
        rc = 2
    except (KeyboardInterrupt, typer.Abort):
        typer.echo("kinrec: interrupted", err=True)
        rc = 130
    except click.exceptions.ClickException as exc:
        typer.echo(f"kinrec: error: {_one_line(exc.format_message())}", err=True)
        rc = exc.exit_code
    except BrokenPipeError:  # `kinrec ... | head`: the reader left; say nothing more
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - the interpreter's final flush must not fail
        rc = 141
    except Exception as exc:  # a bug: one line and its own exit code, never 1 ("nothing recognised")
        if _debug or debug:
            raise
        kind = "out of memory" if isinstance(exc, MemoryError) else f"{type(exc).__name__}: {exc}"
        typer.echo(f"kinrec: internal error: {_one_line(kind)[:300]} (rerun with --debug for the traceback, "
                   "and please report it)", err=True)
        rc = INTERNAL_ERROR
    return 0 if rc is None else int(rc)


def run() -> None:
    sys.exit(main())
