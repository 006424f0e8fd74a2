"""Fixtures the study-app tests share (imports inside them: without the web or browser extra nothing here fails)."""

from __future__ import annotations

import pytest


@pytest.fixture
def app(tmp_path):
    """A study app on a fresh database, its survey model the quadrant test double."""
    from deskorg.web import create_app
    from tests.web.test_web_support import TOKEN, double_organizer

    return create_app(tmp_path / "study.sqlite", TOKEN, organizer=double_organizer)


@pytest.fixture
def admin(app):
    """A client of ``app`` (the researcher's requests add the ``ADMIN`` header)."""
    from tests.web.test_web_support import client

    return client(app)


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium, one per test module."""
    sync_api = pytest.importorskip("playwright.sync_api")
    from tests.web.test_web_support import CHROMIUM, CHROMIUM_ARGS

    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def site(app):
    """``app`` served on a free local port: (app, its URL), its public URL set as --public-url would."""
    from tests.web.test_web_support import LiveServer

    with LiveServer(app) as srv:
        app.state.site.public_url = srv.url
        yield app, srv.url
