"""``deskorg study``: serve the study app, export what it collected (docs/study-app.md)."""

from __future__ import annotations

import click

from ..errors import MissingExtraError
from . import main
from ._common import friendly_errors, refuse_input_as_output


def plain(text: object) -> str:
    """User text made safe for a terminal: control characters (escape sequences, NUL, newlines) shown as
    ``\\xNN`` escapes; printed with ``click.echo``, so brackets are never read as markup."""
    return "".join(ch if ch.isprintable() else ascii(ch)[1:-1] for ch in str(text))


def say(message: str) -> None:
    """A status line on stderr, printed as it is (no markup)."""
    click.echo(message, err=True)


@main.group()
def study() -> None:
    """Run a study in the browser: collect organized desks and satisfaction ratings (docs/study-app.md)."""


@study.command("serve")
@click.option("--db", "db_path", default="study.sqlite", show_default=True, type=click.Path(dir_okay=False),
              help="SQLite database (created, and its schema migrated, on start).")
@click.option("--host", default="127.0.0.1", show_default=True, help="Interface to listen on.")
@click.option("--port", default=8000, show_default=True, type=click.IntRange(1, 65535),
              help="TCP port to listen on.")
@click.option("--admin-token", envvar="DESKORG_ADMIN_TOKEN", default=None,
              help="Token for the researcher pages under /admin/: a strong random one (make it with `deskorg study "
                   "token`); prefer the environment variable DESKORG_ADMIN_TOKEN (a flag is visible to every user "
                   "in `ps`). Without it they answer 403.")
@click.option("--public-url", default=None,
              help="The address participants reach the app at (e.g. https://study.example.org), used in the links "
                   "shown to the researcher; https:// marks the session cookie Secure.  [default: http://HOST:PORT]")
@click.option("--https-only", is_flag=True, help="Mark the session cookie Secure (implied by an https --public-url).")
@click.option("--trusted-proxy", "trusted_proxies", multiple=True, metavar="ADDRESS",
              help="A reverse proxy (IP address or network) whose X-Forwarded-For/-Proto headers are believed; "
                   "repeat for several. Default: none, so every client is known by its own address.")
@click.option("--header-timeout", default=10.0, show_default=True, type=click.FloatRange(0.1, 3600),
              help="Seconds a client has to send a request's head; then 408 and the connection is closed.")
@click.option("--body-timeout", default=30.0, show_default=True, type=click.FloatRange(0.1, 3600),
              help="Seconds a client has to send a request's body; then 408 and the connection is closed.")
@click.option("--per-client-connections", default=64, show_default=True, type=click.IntRange(1, 100_000),
              help="Open connections (and requests in flight) allowed per client address; behind a trusted proxy, "
                   "requests per forwarded address. Participants behind one NAT share it.")
@click.option("--max-connections", default=512, show_default=True, type=click.IntRange(1, 100_000),
              help="Open connections allowed in all (keep it below `ulimit -n`).")
@friendly_errors
def serve(db_path: str, host: str, port: int, admin_token: str | None, public_url: str | None,
          https_only: bool, trusted_proxies: tuple[str, ...], header_timeout: float, body_timeout: float,
          per_client_connections: int, max_connections: int) -> None:
    """Serve the study app in a browser.

    Participants at /p/<token>/, the researcher at /admin/ (docs/study-app.md, "Serving").
    """
    try:
        import logging

        import uvicorn

        from ..web import create_app
        from ..web.app import RedactTokens
        from ..web.serve import Limits, server_config
    except ImportError as e:  # the web extra is missing
        raise MissingExtraError("the study app", "web", e.name) from None

    from_flag = click.get_current_context().get_parameter_source("admin_token") == \
        click.core.ParameterSource.COMMANDLINE
    public_url = public_url or f"http://{host}:{port}"
    try:
        limits = Limits(header_timeout=header_timeout, body_timeout=body_timeout, per_client=per_client_connections,
                        max_connections=max_connections, trusted_proxies=tuple(trusted_proxies))
    except ValueError as e:
        raise click.BadParameter(str(e))
    # a DatabaseError or WeakTokenError: friendly_errors' message, exit 2
    app = create_app(db_path, admin_token, https_only=https_only, public_url=public_url,
                     body_timeout=limits.body_timeout, per_client_requests=limits.per_client)
    if admin_token:
        say(f"researcher pages: {public_url}/admin/ (token from "
            f"{'--admin-token' if from_flag else 'DESKORG_ADMIN_TOKEN'})")
        if from_flag:
            say("warning: --admin-token is visible to other users of this machine (ps, /proc); "
                "prefer: export DESKORG_ADMIN_TOKEN=...")
    else:
        say("no admin token (DESKORG_ADMIN_TOKEN): the researcher pages are off (they answer 403)")
    say(f"database: {plain(db_path)}")
    say(f"proxy headers trusted from: {', '.join(limits.trusted_proxies) or 'nobody'}")
    config = server_config(app, host=host, port=port, limits=limits)  # configures uvicorn's loggers
    logging.getLogger("uvicorn.access").addFilter(RedactTokens())  # participant links are keys: keep them out
    uvicorn.Server(config).run()


@study.command("token")
def token() -> None:
    """Print a strong random admin token.

    256 random bits, e.g. export DESKORG_ADMIN_TOKEN=$(deskorg study token).
    """
    import secrets

    click.echo(secrets.token_urlsafe(32))


@study.command("backup")
@click.option("--db", "db_path", default="study.sqlite", show_default=True,
              type=click.Path(exists=True, dir_okay=False), help="The study database (may be in use by a server).")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="The copy to write (replaced atomically; created readable by its owner only).")
@friendly_errors
def backup(db_path: str, output: str) -> None:
    """Back up the study database (0600, atomic).

    SQLite's online backup, consistent while the server writes, into a file readable by its owner only,
    written beside OUTPUT and renamed over it.
    """
    from ..web.db import backup_database

    refuse_input_as_output([("-o", output)], db_path)  # a backup over its own database would lose it
    n = backup_database(db_path, output)  # a DatabaseError: friendly_errors' message, exit 2
    say(f"backup of {plain(db_path)} -> {plain(output)} ({n} bytes, mode 0600)")


@study.command("export")
@click.option("--db", "db_path", default="study.sqlite", show_default=True,
              type=click.Path(exists=True, dir_okay=False), help="The study database.")
@click.option("--study", "study_id", type=int, default=None,
              help="Which study (id); needed when the database holds several.")
@click.option("-o", "--output", "outdir", required=True, type=click.Path(file_okay=False),
              help="Directory for scenes.jsonl, ratings.csv, summary.md, ...")
@friendly_errors
def export(db_path: str, study_id: int | None, outdir: str) -> None:
    """Export a study's scenes, ratings and summary.

    Scenes for `deskorg train`/`evaluate`, the ratings as CSV, a summary and the researcher's audit log.
    """
    from ..web.db import Database
    from ..web.export import export_study

    db = Database(db_path)
    db.migrate(create=False)  # a database that is not a study is refused (DatabaseError), not given our tables
    studies = db.studies()
    if study_id is None:
        if len(studies) != 1:
            listed = ", ".join(f"{s.id} ({plain(s.name)})" for s in studies) or "none"
            raise click.UsageError(f"the database holds {len(studies)} studies ({listed}); choose one with --study")
        chosen = studies[0]
    else:
        chosen = db.study(study_id)
        if chosen is None:
            raise click.UsageError(f"--study {study_id}: no such study; the database holds "
                                   f"{', '.join(str(s.id) for s in studies) or 'none'}")
    s = export_study(db, chosen, outdir)
    say(f"study {chosen.id} ({plain(chosen.name)}): {s['scenes']} scenes from {s['participants']} participants, "
        f"{s['survey_rated']} survey ratings -> {plain(outdir)}")
    for cond, r in s["ratings"]["conditions"].items():
        if r["n"]:
            say(f"  {cond}: mean {r['mean']:.2f} over {r['n']} ratings")
    w = s["ratings"]["welch_model_vs_random"]
    if w and w["t"] is not None:
        say(f"  Welch model vs random: t = {w['t']:.3f}, dof = {w['dof']:.2f}, p = {w['p']:.3g}")
