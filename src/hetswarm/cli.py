"""The `hetswarm` command line. Each area registers its own commands on `app`."""

from __future__ import annotations

import importlib
import signal
import sys
import traceback

import click
import typer

try:  # typer ≥ 0.20 vendors its own click
    from typer._click.exceptions import ClickException as _TyperClickError
    from typer._click.exceptions import NoArgsIsHelpError as _NoArgs
except ImportError:  # pragma: no cover - older typer uses click itself
    _TyperClickError = click.ClickException
    _NoArgs = ()

from hetswarm.errors import UserError
from hetswarm.interrupt import Interrupted, handling

app = typer.Typer(
    name="hetswarm",
    help="Evolve heterogeneous robot swarms (van Diggelen et al., GECCO '24) on a CPU.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# modules with a `register(app)` function; one line each, in the order they appear in --help
COMMAND_MODULES = [
    "hetswarm.commands.simulate",  # simulate
    "hetswarm.commands.bench",  # bench
    "hetswarm.commands.view",  # view, video
    "hetswarm.commands.evolve",  # evolve, plot evolution
    "hetswarm.commands.validate",  # validate, report
    "hetswarm.commands.studies",  # reproduce, ablate, replicate
    "hetswarm.commands.check",  # check
]


_registered = False


def _register() -> None:
    global _registered
    if not _registered:  # main() may run many times in one process (tests)
        for name in COMMAND_MODULES:
            importlib.import_module(name).register(app)
        _registered = True


def fail(message: str) -> None:
    """Print one line to stderr and exit 2: the CLI's answer to every user error."""
    click.echo(f"error: {' '.join(str(message).split())}", err=True)
    sys.exit(2)


# commands whose output directory resumes where an interrupted call stopped
RESUMABLE = ("evolve", "validate", "reproduce", "replicate")
BUG_HINT = (
    "this is a bug in hetswarm, not a mistake in what you typed: please report it with the command "
    "line and the traceback above"
)


def _command(argv: list[str] | None) -> str:
    words = [a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")]
    return words[0] if words else ""


def interrupted_message(exc: Interrupted, command: str) -> str:
    """One line: what was stopped, by what, and what is on disk."""
    what = f"`hetswarm {command}`" if command else "hetswarm"
    if command in RESUMABLE:
        after = "finished work is kept: run the same command again to resume"
    else:
        after = "no partial file was left"
    return f"interrupted by {exc.name}: {what} stopped; {after}"


def _os_error(exc: OSError) -> str:
    where = f"{exc.filename!s}: " if exc.filename else ""
    return f"{where}{exc.strerror or type(exc).__name__}"


def main(argv: list[str] | None = None) -> None:
    """Entry point: user errors become one line on stderr and exit code 2, never a traceback.

    Ctrl-C exits 130 and SIGTERM 143, with one line; an internal bug shows its traceback and
    asks to be reported (exit 1).
    """
    _register()
    with handling():
        try:
            code = app(args=argv, standalone_mode=False)
        except Interrupted as exc:
            click.echo(interrupted_message(exc, _command(argv)), err=True)
            sys.exit(exc.exit_code)
        except UserError as exc:
            fail(str(exc))
        except _NoArgs:
            sys.exit(0)  # help was shown
        except (click.ClickException, _TyperClickError) as exc:
            fail(" ".join(exc.format_message().split()))
        except (click.exceptions.Exit, typer.Exit) as exc:
            sys.exit(exc.exit_code)
        except (click.Abort, typer.Abort, KeyboardInterrupt):
            click.echo(interrupted_message(Interrupted(signal.SIGINT), _command(argv)), err=True)
            sys.exit(130)
        except BrokenPipeError:
            sys.exit(0)
        except MemoryError:
            fail("out of memory: ask for fewer episodes, robots or a shorter trace (limits: docs/reliability.md)")
        except OSError as exc:  # permissions, disk full, a path that cannot be: the environment, not a bug
            fail(_os_error(exc))
        except Exception:
            traceback.print_exc()
            click.echo(f"hetswarm: {BUG_HINT}", err=True)
            sys.exit(1)
    if isinstance(code, int) and code:  # typer returns the code of an Exit it caught
        sys.exit(code)


if __name__ == "__main__":
    main()
