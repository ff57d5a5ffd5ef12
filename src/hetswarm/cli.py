"""The `hetswarm` command line. Each area registers its own commands on `app`."""

from __future__ import annotations

import importlib
import sys

import click
import typer

try:  # typer ≥ 0.20 vendors its own click
    from typer._click.exceptions import ClickException as _TyperClickError
    from typer._click.exceptions import NoArgsIsHelpError as _NoArgs
except ImportError:  # pragma: no cover - older typer uses click itself
    _TyperClickError = click.ClickException
    _NoArgs = ()

from hetswarm.errors import UserError

app = typer.Typer(
    name="hetswarm",
    help="Evolve heterogeneous robot swarms (van Diggelen et al., GECCO '24) on a CPU.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# modules with a `register(app)` function; one line each, in the order they appear in --help
COMMAND_MODULES = [
    "hetswarm.sim.commands",  # simulate, bench
    "hetswarm.report.commands",  # view, video
    "hetswarm.evolve.commands",  # evolve, plot evolution
    "hetswarm.experiments.commands",  # validate, report, reproduce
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
    click.echo(f"error: {message}", err=True)
    sys.exit(2)


def main(argv: list[str] | None = None) -> None:
    """Entry point: user errors become one line on stderr and exit code 2, never a traceback."""
    _register()
    try:
        app(args=argv, standalone_mode=False)
    except UserError as exc:
        fail(str(exc))
    except _NoArgs:
        sys.exit(0)  # help was shown
    except (click.ClickException, _TyperClickError) as exc:
        fail(" ".join(exc.format_message().split()))
    except (click.exceptions.Exit, typer.Exit) as exc:
        sys.exit(exc.exit_code)
    except (click.Abort, typer.Abort):
        click.echo("aborted", err=True)
        sys.exit(130)
    except KeyboardInterrupt:
        click.echo("interrupted", err=True)
        sys.exit(130)
    except BrokenPipeError:
        sys.exit(0)


if __name__ == "__main__":
    main()
