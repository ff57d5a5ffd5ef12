"""`hetswarm check` (docs/reliability.md): every file hetswarm wrote in a directory against its checksums.

Which checksum lists a directory has is hetswarm.studies.scopes'; this module prints one line per
problem, or records the files as they are with --accept.
"""

from __future__ import annotations

from pathlib import Path

import typer

from hetswarm.errors import UserError


def check(
    directory: Path = typer.Argument(
        ..., help="A run directory (its runs and validations are checked too) or a validation directory."
    ),
    accept: bool = typer.Option(
        False,
        "--accept",
        help="Record the files as they are now (e.g. a directory made by an "
        "older hetswarm): you vouch that they are as hetswarm wrote them.",
    ),
) -> None:
    """Verify every file hetswarm wrote in DIR against its checksums; one line per problem, exit 2 if any."""
    from hetswarm import integrity
    from hetswarm.studies.scopes import checksum_scopes, machine_lines

    found = checksum_scopes(Path(directory))
    if accept:
        for scope in found:
            n = integrity.accept(scope.root, scope.files())
            typer.echo(f"recorded {n} file{'s' if n != 1 else ''} of {scope.root} as they are now")
        return
    problems, listed = [], 0
    for line in machine_lines(found, problems):
        typer.echo(line)
    for scope in found:
        root = scope.root
        if not (root / integrity.FILE).exists():
            present = scope.files()
            if present:
                problems.append(f"{str(root)!r} has no {integrity.FILE}: its {len(present)} file(s) cannot be verified")
            continue
        problems += integrity.verify(root)
        try:
            listed += len(integrity.listed(root))
        except UserError:
            pass
    for line in problems:
        typer.echo(line)
    if problems:
        raise UserError(
            f"{len(problems)} problem{'s' if len(problems) != 1 else ''} in {str(directory)!r}; restore the "
            f"files named above, or if they are as they should be, `hetswarm check {directory} --accept` "
            "records them as they are now"
        )
    typer.echo(
        f"{directory}: intact ({listed} file{'s' if listed != 1 else ''} in {len(found)} checksum list"
        f"{'s' if len(found) != 1 else ''})"
    )


def register(app: typer.Typer) -> None:
    app.command()(check)
