"""The web pages: server-rendered Jinja2 over the same services as the JSON API.

One router per area (`public`, `account`, `submit`); `install_pages(app)` adds them, the stylesheet and the
HTML error pages to an application. Handlers stay thin: parse the request, call one service
function, render a template.
"""

from __future__ import annotations

from fastapi import FastAPI

from app.pages.static import CachedStatic
from app.pages.web import STATIC_DIR


def install_pages(app: FastAPI) -> None:
    """Mount the pages on `app` (after `install_error_handlers`, whose handlers the pages reuse)."""
    from app.pages.account import router as account
    from app.pages.admin import router as admin
    from app.pages.errors import install_html_errors
    from app.pages.methods import router as methods
    from app.pages.public import router as public
    from app.pages.submit import router as submit

    app.mount("/static", CachedStatic(directory=STATIC_DIR), name="static")
    for router in (public, account, submit, methods, admin):
        app.include_router(router)
    install_html_errors(app)
