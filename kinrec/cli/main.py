"""``kinrec`` entry point: wires the sub-commands (one module each) and maps errors to exit codes.

Exit codes: 0 ok; 1 nothing recognised / evaluation below a requested bar; 2 usage or input error.
"""

from __future__ import annotations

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


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    from kinrec.cli.console import warn

    warn(str(message))


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns (and, as a script, exits with) the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    warnings.showwarning = _show_warning  # library warnings (e.g. default intrinsics) as one line
    if "--help" in argv or "-h" in argv:
        refresh_method_help()
    try:
        rc = app(args=argv, prog_name="kinrec", standalone_mode=False)
    except KinrecError as exc:
        if _debug or "--debug" in argv:
            raise
        typer.echo(f"kinrec: error: {exc}", err=True)
        rc = exc.exit_code
    except click.exceptions.UsageError as exc:
        exc.show()
        rc = 2
    except KeyboardInterrupt:
        typer.echo("kinrec: interrupted", err=True)
        rc = 130
    except click.exceptions.ClickException as exc:
        exc.show()
        rc = exc.exit_code
    return 0 if rc is None else int(rc)


def run() -> None:
    sys.exit(main())
