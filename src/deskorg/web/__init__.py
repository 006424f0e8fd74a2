"""The study app: collect organised desks and satisfaction ratings from people in a browser.

Only this package imports the web framework, and only in :mod:`.app` (the
app, its middleware), :mod:`.deps` (the checks routes share, as FastAPI
dependencies), :mod:`.participant_pages` and :mod:`.admin_pages` (the routers).
The database (:mod:`.db`), the placement rules (:mod:`.rules`), the survey
(:mod:`.survey`), the export (:mod:`.export`) and the token policy
(:mod:`.auth`) work without it, as do the server settings (:mod:`.serve`, uvicorn
only) and the security headers every answer carries (:mod:`.headers`) and the shared health check (:mod:`.health`), so that ``deskorg study export`` needs no web
extra.  See ``docs/study-app.md``.
"""

from __future__ import annotations


def create_app(db_path, admin_token=None, **kwargs):
    """The ASGI app over the SQLite database at ``db_path`` (see :func:`deskorg.web.app.create_app`)."""
    from .app import create_app as _create_app

    return _create_app(db_path, admin_token, **kwargs)


__all__ = ["create_app"]
