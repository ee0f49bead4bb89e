"""Who may read the API. Without a token the API is open (it listens on 127.0.0.1 unless told
otherwise). With one (``ROWSIM_API_TOKEN``), every route but ``/api/v1/health`` and
``/api/v1/ready`` needs it, as ``Authorization: Bearer <token>`` or as the cookie ``rowsim_token``;
the web page itself (``/``, ``/web/…``: static files, no data) and the OpenAPI document stay open.
The page reads the token from its URL's fragment (``http://host:8000/#token=…``: a fragment never
reaches a server nor its logs), keeps it in that cookie (SameSite=Strict) and drops it from the
address bar; its fetches and EventSource streams — which cannot send headers — then carry it.
"""

from __future__ import annotations

import hmac
import re
from collections.abc import Mapping
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from shared.model.params import ConfigError

TOKEN_ENV = "ROWSIM_API_TOKEN"
COOKIE = "rowsim_token"
MIN_TOKEN_CHARS = 16
#: what a token is made of: safe in a header, a cookie and a URL fragment as it is
TOKEN_CHARS = re.compile(r"[A-Za-z0-9._~+/=-]+")

bearer = HTTPBearer(auto_error=False, description=f"the token of {TOKEN_ENV} (or the cookie {COOKIE})")

#: what a route that needs the token answers without it
UNAUTHORIZED: dict[int | str, dict[str, Any]] = {401: {"description": f"no token, or not the one of {TOKEN_ENV}"}}


def api_token(env: Mapping[str, str]) -> str | None:
    """The token the API requires, from ``env`` (None: unset or empty, the API is open); a
    :class:`ConfigError` naming the variable for one that is short or has characters outside
    ``TOKEN_CHARS``."""
    value = env.get(TOKEN_ENV)
    if not value:  # unset, or set empty (compose's ${ROWSIM_API_TOKEN:-} when it is not given)
        return None
    if len(value) < MIN_TOKEN_CHARS or not TOKEN_CHARS.fullmatch(value):
        raise ConfigError(
            f"{TOKEN_ENV}: a token is at least {MIN_TOKEN_CHARS} characters of A-Z a-z 0-9 . _ ~ + / = - "
            f"(e.g. python -c 'import secrets; print(secrets.token_urlsafe(24))'); unset it for an open API"
        )
    return value


def require_token(
    request: Request, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]
) -> None:
    """A 401 unless the request carries the app's token (``request.app.state.token``)."""
    token: str | None = request.app.state.token
    if token is None:
        return
    given = credentials.credentials if credentials is not None else request.cookies.get(COOKIE)
    if given is None or not hmac.compare_digest(given.encode(), token.encode()):
        raise HTTPException(
            status_code=401,
            detail=f"this API needs its token: Authorization: Bearer <{TOKEN_ENV}> "
            "(the web page: open it as /#token=…)",
            headers={"WWW-Authenticate": "Bearer"},
        )
