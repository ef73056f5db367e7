"""``kinrec`` entry point: wires the sub-commands (one module each) and maps errors to exit codes.

Exit codes: 0 ok; 1 nothing recognised / evaluation below a requested bar; 2 usage or input error;
3 internal error (a bug: one line, ``--debug`` shows the traceback); 130 interrupted. A crash is
never exit 1, so that scripts can tell it from "nothing recognised". Every error is one stderr line.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
import warnings

import typer
from typer import _click as click
from typer.core import TyperCommand, TyperGroup

from kinrec.errors import KinrecError

# name -> (module in kinrec.cli, one-line help). Commands are imported only when run or asked for
# their own --help, so `kinrec --help` and `--version` load neither Open3D nor any command
# (tests/cli/test_lazy_main.py checks these lines against each module's docstring).
COMMANDS: dict[str, tuple[str, str]] = {
    "segment": ("segment", "Segment scenes into tables and the objects standing on them."),
    "describe": ("describe", "Print a descriptor of whole object views (PCD files)."),
    "train": ("train", "Learn objects from views into an HDF5 model database."),
    "recognize": ("recognize", "Find and name objects in scenes against a model database."),
    "evaluate": ("evaluate", "Score recognition on a dataset against ground truth, with the papers' figures."),
    "capture": ("capture", "Capture frames from an OpenNI2 device (or convert an .oni recording) to PCD files "
                           "and/or RGB-D PNGs."),
    "db": ("db", "Inspect and edit a model database: info, list, show, remove, export."),
    "render": ("render", "Render Kinect-like RGB-D views of a mesh, or synthetic table scenes with exact "
                         "ground truth."),
}


def _help(doc: str | None) -> str:
    """A module docstring as help text: paragraphs kept, the lines inside each joined (rich re-wraps)."""
    paras = [" ".join(line.strip() for line in p.splitlines()) for p in (doc or "").strip().split("\n\n")]
    return "\n\n".join(paras)


def _build(name: str) -> click.Command:
    """Import one command's module and turn it into a click command."""
    module = importlib.import_module(f"kinrec.cli.{COMMANDS[name][0]}")
    if "kinrec.cli.options" in sys.modules:  # list pipelines registered since the options were made
        sys.modules["kinrec.cli.options"].refresh_method_help()
    if name == "db":
        command = typer.main.get_command(module.app)
        command.help = _help(module.__doc__)
    else:
        single = typer.Typer(add_completion=False, context_settings={"help_option_names": ["-h", "--help"]})
        single.command(name, help=_help(module.__doc__))(module.command)
        command = typer.main.get_command(single)
    command.name = name
    return command


class _LazyCommands(dict):
    """The group's command table: every name listed at once, each module imported on first use."""

    def __init__(self, eager: dict) -> None:
        super().__init__(eager)
        self.order = [*COMMANDS, *(n for n in eager if n not in COMMANDS)]

    def loaded(self, name: str) -> bool:
        return super().__contains__(name)

    def _load(self, name: str) -> None:
        if name in COMMANDS and not super().__contains__(name):
            super().__setitem__(name, _build(name))

    def get(self, name, default=None):  # noqa: ANN001, ANN201
        self._load(name)
        return super().get(name, default)

    def __getitem__(self, name: str) -> click.Command:
        self._load(name)
        return super().__getitem__(name)

    def __contains__(self, name: object) -> bool:
        return name in COMMANDS or super().__contains__(name)

    def __iter__(self):  # noqa: ANN204
        return iter(self.order)

    def __len__(self) -> int:
        return len(self.order)

    def keys(self):  # noqa: ANN201
        return list(self.order)

    def items(self):  # noqa: ANN201
        return [(n, self[n]) for n in self.order]

    def values(self):  # noqa: ANN201
        return [self[n] for n in self.order]


class LazyGroup(TyperGroup):
    """The root group: lists the commands from ``COMMANDS`` and imports one only when it runs."""

    def __init__(self, *args, **kwargs) -> None:  # noqa: ANN002, ANN003
        super().__init__(*args, **kwargs)
        self.commands = _LazyCommands(self.commands)
        self._listing = False

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(self.commands.order)  # TyperGroup's sorts by panel, which would import every command

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        table = self.commands
        if self._listing and cmd_name in COMMANDS and not table.loaded(cmd_name):
            short = COMMANDS[cmd_name][1]
            return TyperCommand(cmd_name, help=short, short_help=short)  # for the listing only
        return super().get_command(ctx, cmd_name)

    def format_help(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        self._listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self._listing = False


app = typer.Typer(
    name="kinrec",
    help="Learn household objects from RGB-D views, then find and name them on a table.",
    no_args_is_help=True,
    cls=LazyGroup,
    add_completion=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

_debug = False


def _version(value: bool) -> None:
    if value:
        from kinrec import __version__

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
