"""The study's web page: a Starlette app over one study folder, served by uvicorn.

The app serves the page, its two static files and a small JSON API, and nothing else (no
file of the study folder, no directory listing): ::

    GET  /                        the page
    GET  /static/app.js|style.css the page's script and style
    GET  /api/study               title, instructions, consent text, playback rate
    POST /api/session             {code, consent}: record consent, return progress
    GET  /api/clip?code=C         the participant's current clip and its stimulus
    POST /api/answer              {code, clip, answer, response_ms}: store, return progress
    GET  /api/clip/ID/video?code= the video of the participant's current clip (video mode)

Which clip is current is read from the answers database on every request, so the page
holds no state the server does not have. Starlette and uvicorn are imported inside the
functions here only (`pip install 'cttm[study]'`).
"""

from __future__ import annotations

import json
import socket
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

from cttm.exceptions import ConfigError, OptionalDependencyError
from cttm.study.plan import StudyPlan, read_plan, read_stimuli
from cttm.study.store import AnswerStore, StudyRequestError

__all__ = ["LOOPBACK_HOSTS", "check_address", "create_app", "is_loopback", "serve"]

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
STATIC_FILES = {"app.js": "text/javascript", "style.css": "text/css"}
# A request body larger than this is not an answer.
MAX_BODY_BYTES = 4096
_HEADERS = {
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; "
                               "frame-ancestors 'none'; base-uri 'none'; form-action 'self'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}


def _framework() -> Any:
    try:
        import starlette  # noqa: F401
    except ImportError:
        raise OptionalDependencyError(
            "The observer study's web page needs Starlette and uvicorn: pip install "
            "'cttm[study]'") from None
    from starlette import applications, responses, routing

    return applications, responses, routing


def is_loopback(host: str) -> bool:
    return host in LOOPBACK_HOSTS or host.startswith("127.")


def _static(name: str) -> str:
    return resources.files("cttm.study").joinpath("static", name).read_text(encoding="utf-8")


def create_app(folder: str | Path, *, allowed_hosts: list[str] | None = None,
               title: str = "Observer study") -> Any:
    """The Starlette app of the study in `folder`.

    Parameters
    ----------
    allowed_hosts : list of str, optional
        Host names the app answers to (a request for another Host header is refused, which
        keeps a page of another site from reaching the local server by a DNS trick);
        default the loopback names. ``["*"]`` allows any.
    """
    applications, responses, routing = _framework()
    from starlette.middleware import Middleware
    from starlette.middleware.trustedhost import TrustedHostMiddleware

    root = Path(folder)
    plan: StudyPlan = read_plan(root)
    stimuli = read_stimuli(root, plan)
    store = AnswerStore(root, plan)
    pages = {name: _static(name) for name in STATIC_FILES}
    index = _static("index.html")
    JSONResponse = responses.JSONResponse

    def refuse(message: str, status: int) -> Any:
        return JSONResponse({"error": message}, status_code=status, headers=_HEADERS)

    def ok(data: dict[str, Any]) -> Any:
        return JSONResponse(data, headers=_HEADERS)

    async def body_of(request: Any) -> dict[str, Any]:
        raw = await request.body()
        if len(raw) > MAX_BODY_BYTES:
            raise StudyRequestError(f"The request is larger than {MAX_BODY_BYTES} bytes; "
                                    "nothing was stored.", status=413)
        try:
            data = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            raise StudyRequestError("The request body must be a JSON object; nothing was "
                                    "stored.") from None
        if not isinstance(data, dict):
            raise StudyRequestError("The request body must be a JSON object; nothing was "
                                    "stored.")
        return data

    def guarded(handler: Any) -> Any:
        async def endpoint(request: Any) -> Any:
            try:
                return await handler(request)
            except StudyRequestError as exc:
                return refuse(str(exc), exc.status)

        return endpoint

    async def page(request: Any) -> Any:
        return responses.HTMLResponse(index, headers=_HEADERS)

    async def static(request: Any) -> Any:
        name = request.path_params["name"]
        if name not in STATIC_FILES:
            return refuse("Not found.", 404)
        return responses.Response(pages[name], media_type=STATIC_FILES[name],
                                  headers=_HEADERS)

    async def study(request: Any) -> Any:
        return ok({"title": title, "instructions": plan.instructions, "consent": plan.consent,
                   "break_every": plan.break_every, "closed": store.closed_at,
                   "playback_rate": float(plan.stimulus.get("playback_rate", 1.0))})

    async def session(request: Any) -> Any:
        data = await body_of(request)
        code, consent = data.get("code"), data.get("consent", False)
        if not isinstance(consent, bool):
            raise StudyRequestError("'consent' must be true or false.")
        agent = request.headers.get("user-agent", "")
        if consent:
            state = store.consent(code, agent)
        else:
            state = store.progress(code)
        return ok({**state, "consented": store.has_consented(code)})

    async def clip(request: Any) -> Any:
        code = request.query_params.get("code")
        state = store.serve_current(code)
        if state["finished"]:
            return ok(state)
        clip_id = state["current"]
        position = state["position"]
        stimulus = {k: v for k, v in stimuli[clip_id].items() if k != "video"}
        every = plan.break_every
        return ok({**state, "clip": clip_id, "stimulus": stimulus,
                   "break_before": bool(every and position and position % every == 0)})

    async def answer(request: Any) -> Any:
        data = await body_of(request)
        missing = [k for k in ("code", "clip", "answer", "response_ms") if k not in data]
        if missing:
            raise StudyRequestError(f"The answer lacks {', '.join(missing)}; nothing was "
                                    "stored.")
        state = store.record(data["code"], data["clip"], data["answer"], data["response_ms"],
                             request.headers.get("user-agent", ""))
        return ok(state)

    async def video(request: Any) -> Any:
        code = request.query_params.get("code")
        clip_id = request.path_params["clip"]
        state = store.progress(code)
        if state["current"] != clip_id or "video" not in stimuli.get(clip_id, {}):
            raise StudyRequestError(f"Clip {clip_id[:40]!r} is not a video clip being shown "
                                    f"to {code!r}.", status=403)
        return responses.FileResponse(stimuli[clip_id]["video"], headers=_HEADERS)

    async def not_found(request: Any, exc: Any) -> Any:
        status = getattr(exc, "status_code", 404)
        return refuse("Not found." if status == 404 else "Method not allowed.", status)

    hosts = list(allowed_hosts) if allowed_hosts is not None else list(LOOPBACK_HOSTS)
    routes = [
        routing.Route("/", page, methods=["GET"]),
        routing.Route("/static/{name}", static, methods=["GET"]),
        routing.Route("/api/study", guarded(study), methods=["GET"]),
        routing.Route("/api/session", guarded(session), methods=["POST"]),
        routing.Route("/api/clip", guarded(clip), methods=["GET"]),
        routing.Route("/api/answer", guarded(answer), methods=["POST"]),
        routing.Route("/api/clip/{clip}/video", guarded(video), methods=["GET"]),
    ]
    app = applications.Starlette(
        routes=routes, exception_handlers={404: not_found, 405: not_found},
        middleware=[Middleware(TrustedHostMiddleware, allowed_hosts=hosts)])
    app.state.store = store
    app.state.plan = plan
    return app


def check_address(host: str, port: Any) -> None:
    """ConfigError unless `port` is a port number and (host, port) can be listened on now."""
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise ConfigError(f"The 'port' parameter must be an int in [1, 65535]. Got {port!r}.")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as exc:
            raise ConfigError(f"Cannot listen on {host}:{port} ({exc.strerror or exc}); is "
                              "another server using the port? Choose another --port.") \
                from None


def serve(folder: str | Path, *, host: str = "127.0.0.1", port: int = 8765,
          log_level: str = "warning", on_ready: Callable[[str], None] | None = None) -> None:
    """Serve the study in `folder` until interrupted (Ctrl-C).

    `on_ready(url)` is called once the study is read and the address is free.
    """
    try:
        import uvicorn
    except ImportError:
        raise OptionalDependencyError(
            "The observer study's web page needs Starlette and uvicorn: pip install "
            "'cttm[study]'") from None
    hosts = list(LOOPBACK_HOSTS) if is_loopback(host) else ["*"]
    app = create_app(folder, allowed_hosts=hosts)
    try:
        check_address(host, port)
        if on_ready is not None:
            shown = "localhost" if is_loopback(host) else host
            on_ready(f"http://{shown}:{port}/")
        uvicorn.run(app, host=host, port=port, log_level=log_level)
    finally:
        app.state.store.close()
