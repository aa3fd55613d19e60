"""The web page: upload a course, set the rider, get the plan (``pacing serve``).

FastAPI on uvicorn.  One page (``templates/index.html`` with
``static/app.js``) posts a form to ``POST /api/solve`` and draws the
answer with plotly.js, which is served from the ``plotly`` Python package
on this machine (``/static/vendor/plotly.min.js``): nothing is fetched from
the internet.

Routes
------
``GET /``
    The page.
``POST /api/solve``
    Multipart form: ``course_file`` (an upload) or ``track`` (a bundled
    course), ``preset`` and the rider fields (`RIDER_FIELDS`),
    ``model_preset`` and the model fields (`MODEL_FIELDS`), ``method``,
    ``plan`` (``km`` or ``climb``) and the export fields (`EXPORT_FIELDS`,
    all optional).
    200: the solve as JSON (`pacing.web.jobs.run_solve`) with download
    links.  4xx/5xx: ``{"error": "one line"}``: 400 no course, 404 unknown
    bundled course, 413 file over the limit, 422 bad form, impossible rider,
    unreadable or infeasible course, failed or timed-out solve; 503 every
    solve slot taken.
``GET /api/results/{token}/{name}``
    The files of a recent solve (the last `RESULTS_KEPT`, at most
    `RESULTS_MAX_BYTES` together, in memory), each of `DOWNLOADS`:
    ``plan.csv``, ``segments.csv``, ``summary.json``, ``targets.csv`` and
    the head-unit and trainer files of `pacing.export` (``workout.fit``,
    ``course.fit``, ``workout.zwo``, ``workout.erg``, ``workout.mrc``),
    which the form's ``plan`` (per km or per climb) and export fields
    (`EXPORT_FIELDS`) shape.  FIT files are sent as bytes
    (``application/vnd.ant.fit``), the others as UTF-8 text.

Uploads are copied to server-named temporary files (the client's name is
used only for display and for a recognised extension) and removed when the
solve has ended.  The size limit is counted on the bytes as they arrive
(`UploadLimit`), so an upload without a Content-Length (HTTP chunked
transfer) is stopped at the limit too, before more than the limit is
stored anywhere.
"""
from __future__ import annotations

import asyncio
import importlib.util
import logging
import os
import re
import secrets
import shutil
import tempfile
import threading
from collections import OrderedDict
from contextlib import asynccontextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Callable, Literal

from fastapi import FastAPI, File, Form, HTTPException, Request, UploadFile
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from fastapi.templating import Jinja2Templates
from pydantic import ConfigDict, Field, create_model
from starlette.exceptions import HTTPException as StarletteHTTPException

from ..errors import InputError
from ..export import FILES as EXPORT_FILES
from ..export import ExportOptions
from ..model import PRESETS as MODEL_PRESETS
from ..model import Model, make_model
from ..plan import PLAN_BY
from ..targets import TARGETS_RANGE
from ..rider import PRESETS, Rider
from ..solvers import METHODS
from .jobs import PoolFull, SolvePool, run_solve

log = logging.getLogger("pacing.web")

HERE = Path(__file__).resolve().parent
#: The bundled courses and riders: the package data (``tracks/`` links to it), so a wheel has them too.
TRACKS_DIR = HERE.parent / "data"
#: Largest course upload [bytes].
MAX_UPLOAD_BYTES = 20 * 1024 * 1024
#: Extensions `pacing.io.read_course` knows; anything else is saved without one (read by content).
COURSE_SUFFIXES = (".csv", ".gpx", ".tcx", ".fit")
#: Solves whose files stay downloadable ...
RESULTS_KEPT = 64
#: The files of a solve the page offers.
DOWNLOADS = ("plan.csv", "segments.csv", "summary.json", "targets.csv") + EXPORT_FILES
MEDIA_TYPES = {".csv": "text/csv; charset=utf-8", ".json": "application/json; charset=utf-8",
               ".fit": "application/vnd.ant.fit", ".zwo": "application/xml; charset=utf-8",
               ".erg": "text/plain; charset=utf-8", ".mrc": "text/plain; charset=utf-8"}
PLAN_LABELS = {"km": "per kilometre", "climb": "per climb, descent and flat"}
#: ... within this many bytes of files together (the oldest go first).
RESULTS_MAX_BYTES = 128 * 1024 * 1024
#: Room for the form's own fields beside the course file in a request body [bytes].
FORM_SLACK_BYTES = 64 * 1024
METHOD_LABELS = {"constant": "Constant critical power", "heuristic": "Heuristic (the report's greedy search)",
                 "nlp": "NLP (optimal, CasADi + IPOPT)",
                 "exact": "Exact (optimal with a certificate; the report's model only)"}
#: The page's method: the exact solver for the report's model (milliseconds, certified), else the NLP.
DEFAULT_METHOD = "exact"
FALLBACK_METHOD = "nlp"


@dataclass(frozen=True)
class FormField:
    """A field of the form, derived from an option dataclass's `pacing.options.Spec`.

    ``kind`` is ``"number"`` (with ``min`` and ``max``, the field's physical
    bounds), or ``"select"`` (with ``choices``; a bool is the choice of
    ``true`` and ``false``).  The same bounds are the HTML input constraints
    and the server's typed validation; the dataclass then checks what is
    left (critical power below maximum power).  ``optional``: the field may
    be left empty (its default is None, "the method's default").
    """

    name: str
    label: str
    unit: str
    help: str
    kind: str
    min: float | None = None
    max: float | None = None
    choices: tuple = ()
    optional: bool = False


def form_fields(cls, names) -> tuple[FormField, ...]:
    """The `FormField` of each named field of `cls`."""
    specs = cls.specs()
    out = []
    for name in names:
        spec = specs[name]
        unit = "" if spec.unit in ("", "-") else spec.unit.replace("^2", "²").replace("^3", "³")
        if spec.kind == "bool":
            out.append(FormField(name, spec.label or name, unit, spec.help, "select", choices=("true", "false")))
        elif spec.kind == "choice":
            out.append(FormField(name, spec.label or name, unit, spec.help, "select", choices=spec.choices))
        else:
            out.append(FormField(name, spec.label or name, unit, spec.help, "number", spec.low, spec.high,
                                 optional=spec.nullable))
    return tuple(out)


#: The rider fields on the page.
RIDER_FIELDS = form_fields(Rider, ("mass_kg", "cp_w", "pmax_w", "awc_j", "cda_m2", "crr", "rho_kg_m3"))
#: The model fields on the page (beside the model preset).
MODEL_FIELDS = form_fields(Model, ("inertia", "fatigue", "wind_speed_ms", "wind_from_deg"))
#: The fields of the head-unit and trainer files (`pacing.export.ExportOptions`), all of them.
EXPORT_FIELDS = form_fields(ExportOptions, tuple(ExportOptions.specs()))


def _form_type(f: FormField):
    if f.kind == "number":
        return (float | None, Field(None, ge=f.min, le=f.max, allow_inf_nan=False))
    if f.choices == ("true", "false"):
        return (bool | None, None)
    return (Literal[f.choices] | None, None)


SolveForm = create_model(
    "SolveForm",
    __config__=ConfigDict(extra="forbid"),
    method=(Literal[METHODS] | None, None),  # None: DEFAULT_METHOD for the report's model, else FALLBACK_METHOD
    track=(str | None, Field(None, max_length=200)),
    preset=(str, Field("ecmi2009", max_length=200)),
    model_preset=(Literal[tuple(MODEL_PRESETS)], "report"),
    plan=(Literal[PLAN_BY], "climb"),
    targets=(int | None, Field(None, ge=TARGETS_RANGE[0], le=TARGETS_RANGE[1])),
    course_file=(Any, None),  # the upload, read by its own File() parameter; declared so that extra="forbid" lets it be
    **{f.name: _form_type(f) for f in RIDER_FIELDS + MODEL_FIELDS + EXPORT_FIELDS},
)
SolveForm.__doc__ = ("The solve form: method, bundled course, rider preset and fields, model preset and fields "
                     "(None: the preset's), plan sections and export fields (None: the default).")


def bundled_tracks(tracks_dir: Path | None = TRACKS_DIR) -> dict[str, Path]:
    """Course files in `tracks_dir` by file name (CSV, GPX, TCX, FIT, optionally .gz)."""
    if tracks_dir is None or not Path(tracks_dir).is_dir():
        return {}
    out = {}
    for p in sorted(Path(tracks_dir).iterdir()):
        suffixes = [s.lower() for s in p.suffixes]
        if suffixes and suffixes[-1] == ".gz":
            suffixes.pop()
        if p.is_file() and suffixes and suffixes[-1] in COURSE_SUFFIXES:
            out[p.name] = p
    return out


def rider_presets(tracks_dir: Path | None = TRACKS_DIR) -> dict[str, Rider]:
    """`pacing.rider.PRESETS` and the rider files in ``tracks/riders``."""
    out = dict(PRESETS)
    folder = None if tracks_dir is None else Path(tracks_dir) / "riders"
    if folder is not None and folder.is_dir():
        for p in sorted(folder.glob("*.toml")):
            try:
                rider = Rider.from_toml(p)
            except InputError as exc:
                log.warning("skipping rider file: %s", exc)
                continue
            out.setdefault(p.stem, rider)
    return out


_UNSAFE = re.compile(r"[^\w.+ ()-]+")


def display_name(filename: str | None) -> str:
    """The client's file name, for display only: its last component, tame characters, at most 80 long."""
    name = re.split(r"[\\/]", filename or "")[-1]
    name = _UNSAFE.sub("_", name).strip(" .") or "upload"
    return name if len(name) <= 80 else name[:38] + "..." + name[-39:]


def safe_suffix(filename: str | None) -> str:
    """A recognised course extension of the client's file name (``.gpx``, ``.fit.gz``, ...) or ``""``."""
    suffixes = [s.lower() for s in Path(display_name(filename)).suffixes]
    gz = bool(suffixes) and suffixes[-1] == ".gz"
    if gz:
        suffixes.pop()
    if suffixes and suffixes[-1] in COURSE_SUFFIXES:
        return suffixes[-1] + (".gz" if gz else "")
    return ".gz" if gz else ""


def _field_message(err: dict) -> str:
    """One pydantic error as a line a rider understands."""
    loc = [str(x) for x in err.get("loc", ()) if x not in ("body", "form")]
    key = loc[-1] if loc else "form"
    labels = {f.name: f"{f.label} [{f.unit}]" if f.unit else f.label
              for f in RIDER_FIELDS + MODEL_FIELDS + EXPORT_FIELDS}
    labels.update(method="Method", track="Bundled course", preset="Rider preset", course_file="Course file",
                  model_preset="Model preset", plan="Targets", targets="Number of targets")
    return f"{labels.get(key, key)}: {err.get('msg', 'invalid')}"


class ResultStore:
    """The files of the last `size` solves, at most `max_bytes` together, by an unguessable token.

    The oldest solves are dropped first; a solve whose files alone are over
    `max_bytes` is not kept (`put` returns None: the page then offers no
    download, and says why).
    """

    def __init__(self, size: int = RESULTS_KEPT, max_bytes: int = RESULTS_MAX_BYTES):
        self.size = size
        self.max_bytes = max_bytes
        self._items: OrderedDict[str, dict] = OrderedDict()
        self._bytes: dict[str, int] = {}
        self._lock = threading.Lock()

    @property
    def bytes(self) -> int:
        """Bytes of the files kept now."""
        with self._lock:
            return sum(self._bytes.values())

    def put(self, files: dict) -> str | None:
        size = sum(len(v.encode("utf-8")) if isinstance(v, str) else len(v) for v in files.values())
        if size > self.max_bytes:
            return None
        token = secrets.token_urlsafe(16)
        with self._lock:
            self._items[token] = files
            self._bytes[token] = size
            while len(self._items) > self.size or sum(self._bytes.values()) > self.max_bytes:
                old, _ = self._items.popitem(last=False)
                self._bytes.pop(old)
        return token

    def get(self, token: str) -> dict | None:
        with self._lock:
            return self._items.get(token)


def _error(status: int, message: str, headers: dict | None = None) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status, headers=headers)


#: The refusal of an oversized body closes the connection, so that the server reads no more of it.
_CLOSE = {"Connection": "close"}


class UploadLimit:
    """ASGI middleware: a POST body over `limit` bytes is refused with 413, counted as it arrives.

    A Content-Length over the limit is refused before anything is read; a
    body without one (chunked transfer) is counted chunk by chunk and
    refused at the first byte over the limit, so nothing larger is ever
    parsed, spooled to a temporary file or kept.  The refusal is an
    `HTTPException` raised from the body's stream, which the app turns into
    its one-line JSON error.
    """

    def __init__(self, app, limit: int, message: Callable[[int | None], str]):
        self.app = app
        self.limit = limit
        self.message = message

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope.get("method") != "POST":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or ())
        length = headers.get(b"content-length", b"").decode("latin-1")
        if length.isdigit() and int(length) > self.limit:
            await _error(413, self.message(int(length)), _CLOSE)(scope, receive, send)
            return
        received = 0

        async def limited():
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.limit:
                    raise HTTPException(413, self.message(None), headers=_CLOSE)
            return message

        await self.app(scope, limited, send)


def create_app(*, workers: int = 2, time_limit_s: float = 60.0, max_upload_bytes: int = MAX_UPLOAD_BYTES,
               tracks_dir: Path | None = TRACKS_DIR, target=run_solve) -> FastAPI:
    """The web app.

    Parameters
    ----------
    workers : int
        Solves that may run at once; one more gets HTTP 503.
    time_limit_s : float
        Wall time [s] of one solve before it is stopped (HTTP 422).
    max_upload_bytes : int
        Largest course upload [bytes] (HTTP 413 beyond).
    tracks_dir : Path or None
        Folder of bundled courses (and ``riders/``) the page offers.
    target : callable
        What a solve runs (`pacing.web.jobs.run_solve`; tests swap it).
    """
    tracks = bundled_tracks(tracks_dir)
    presets = rider_presets(tracks_dir)
    store = ResultStore()
    limit_mb = f"{max_upload_bytes / 2**20:g} MB" if max_upload_bytes >= 2**20 else f"{max_upload_bytes} bytes"
    state: dict = {}

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        state["tmp"] = app.state.upload_dir = Path(tempfile.mkdtemp(prefix="pacing-web-"))
        state["pool"] = pool = SolvePool(workers=workers, time_limit_s=time_limit_s, target=target)
        app.state.pool = pool
        await asyncio.get_running_loop().run_in_executor(None, pool.warm_up)
        try:
            yield
        finally:
            pool.close()
            shutil.rmtree(state["tmp"], ignore_errors=True)

    app = FastAPI(title="pacing", lifespan=lifespan, docs_url=None, redoc_url=None)
    app.state.max_upload_bytes = max_upload_bytes
    app.state.tracks = tracks
    templates = Jinja2Templates(directory=str(HERE / "templates"))

    # -- errors: one line of JSON, never a traceback ---------------------------
    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError):
        return _error(422, "; ".join(_field_message(e) for e in exc.errors()) or "invalid form")

    @app.exception_handler(StarletteHTTPException)  # FastAPI's HTTPException and the router's 404/405
    async def _http(request: Request, exc: StarletteHTTPException):
        return _error(exc.status_code, str(exc.detail), getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception):
        log.exception("unexpected error on %s", request.url.path)
        return _error(500, f"internal error ({type(exc).__name__}); the server log has the details")

    def too_large(length: int | None) -> str:
        size = f"{length / 2**20:.1f} MB" if length is not None else "more than that"
        return f"the upload is {size}, more than the limit of {limit_mb}"

    app.add_middleware(UploadLimit, limit=max_upload_bytes + FORM_SLACK_BYTES, message=too_large)

    # -- the page --------------------------------------------------------------
    @app.get("/", response_class=HTMLResponse)
    async def index(request: Request):
        return templates.TemplateResponse(request, "index.html", {
            "fields": RIDER_FIELDS,
            "model_fields": MODEL_FIELDS,
            "export_fields": EXPORT_FIELDS,
            "export_defaults": ExportOptions().to_dict(),
            "plans": PLAN_LABELS,
            "targets_range": TARGETS_RANGE,
            "presets": {k: r.to_dict() for k, r in presets.items()},
            "model_presets": {k: make_model(k).to_dict() for k in MODEL_PRESETS},
            "tracks": list(tracks),
            "default_track": "ecmi2009-proxy.csv" if "ecmi2009-proxy.csv" in tracks else next(iter(tracks), None),
            "methods": {m: METHOD_LABELS.get(m, m) for m in METHODS},
            "default_method": DEFAULT_METHOD,
            "limit_mb": limit_mb,
            "limit_bytes": max_upload_bytes,
            "accept": ",".join(COURSE_SUFFIXES + (".gz",)),
            "time_limit_s": f"{time_limit_s:g}",
        })

    @app.get("/static/vendor/plotly.min.js")
    async def plotly_js():
        path = _plotly_js()
        if path is None:
            return Response("/* plotly is not installed: pip install 'pacing[web]' */",
                            media_type="text/javascript", status_code=404)
        return FileResponse(path, media_type="text/javascript", headers={"Cache-Control": "max-age=86400"})

    # after the plotly route, which lives outside the folder
    app.mount("/static", StaticFiles(directory=str(HERE / "static")), name="static")

    # -- the solve -------------------------------------------------------------
    @app.post("/api/solve")
    async def api_solve(form: Annotated[SolveForm, Form()],
                        course_file: Annotated[UploadFile | None, File()] = None):
        upload = course_file if course_file is not None and course_file.filename else None
        if upload is not None and form.track:
            raise HTTPException(400, "give either a course file or a bundled course, not both")
        rider = _rider(form, presets)
        if upload is None:
            if not form.track:
                raise HTTPException(400, "no course: upload a course file or pick a bundled one")
            if form.track not in tracks:
                raise HTTPException(404, f"no bundled course {form.track!r}; expected one of {', '.join(tracks)}")
            path, shown, owned = tracks[form.track], form.track, False
        else:
            shown = display_name(upload.filename)
            path, owned = await _save_upload(upload, state["tmp"], max_upload_bytes, shown, limit_mb), True

        def cleanup():
            if owned:
                path.unlink(missing_ok=True)

        model = _model(form)
        method = form.method or (DEFAULT_METHOD if make_model(model["preset"], **{k: v for k, v in model.items()
                                                                                   if k != "preset"}).is_report
                                 else FALLBACK_METHOD)
        job = {"path": str(path), "display_name": shown, "rider": rider.to_dict(), "model": model,
               "method": method, "plan": form.plan, "targets": form.targets, "export": _export(form)}
        try:
            future = state["pool"].submit(job, cleanup=cleanup)
        except PoolFull as exc:
            cleanup()
            raise HTTPException(503, str(exc), headers={"Retry-After": "30"}) from None
        # shielded: a client that goes away must not cancel the future, whose thread frees the slot
        kind, value = await asyncio.shield(asyncio.wrap_future(future))
        if kind != "ok":
            message = str(value).replace(str(path), shown).replace(path.name, shown)
            if kind == "error":
                log.error("solve of %s failed unexpectedly: %s", shown, message)
                return _error(500, f"internal error in the solver ({message}); the server log has the details")
            prefix = {"input": "", "solve": "solve failed: ", "timeout": ""}[kind]
            return _error(422, prefix + message)
        files = value.pop("files")
        token = store.put(files)
        value["downloads"] = ({name: f"/api/results/{token}/{name}" for name in DOWNLOADS if name in files}
                              if token is not None else {})
        value["rider"] = rider.to_dict()
        return JSONResponse(value)

    @app.get("/api/results/{token}/{name}")
    async def download(token: str, name: Literal[DOWNLOADS]):
        files = store.get(token)
        if files is None or name not in files:
            raise HTTPException(404, "no such result: it may be older than the last "
                                     f"{RESULTS_KEPT} solves; solve again")
        content = files[name]  # str (text files) or bytes (FIT)
        body = content.encode("utf-8") if isinstance(content, str) else bytes(content)
        return Response(body, media_type=MEDIA_TYPES[Path(name).suffix],
                        headers={"Content-Disposition": f'attachment; filename="{name}"'})

    return app


def _rider(form, presets: dict[str, Rider]) -> Rider:
    """The rider of the form: the preset with the fields given changed (`Rider` validates)."""
    if form.preset not in presets:
        raise HTTPException(422, f"Rider preset: unknown preset {form.preset!r}; expected one of "
                                 f"{', '.join(sorted(presets))}")
    base = presets[form.preset]
    changes = {f.name: getattr(form, f.name) for f in RIDER_FIELDS
               if getattr(form, f.name) is not None and getattr(form, f.name) != getattr(base, f.name)}
    try:
        return base.replace(**changes, name=f"{base.name} (edited)" if changes else base.name)
    except InputError as exc:
        raise HTTPException(422, f"impossible rider: {exc}") from None


def _model(form) -> dict:
    """The model of the form: its preset and the fields given (`pacing.model.make_model` checks them)."""
    changes = {f.name: getattr(form, f.name) for f in MODEL_FIELDS if getattr(form, f.name) is not None}
    try:
        make_model(form.model_preset, **changes)
    except InputError as exc:
        raise HTTPException(422, f"impossible model: {exc}") from None
    return {"preset": form.model_preset, **changes}


def _export(form) -> dict:
    """The export fields given on the form (`pacing.export.ExportOptions` checks them together)."""
    values = {f.name: getattr(form, f.name) for f in EXPORT_FIELDS if getattr(form, f.name) is not None}
    try:
        ExportOptions(**values)
    except InputError as exc:
        raise HTTPException(422, f"head-unit files: {exc}") from None
    return values


async def _save_upload(upload: UploadFile, folder: Path, limit: int, shown: str, limit_mb: str) -> Path:
    """Copy an upload to a new server-named file in `folder`, within `limit` bytes."""
    fd, name = tempfile.mkstemp(prefix="upload-", suffix=safe_suffix(upload.filename), dir=folder)
    path = Path(name)
    size = 0
    try:
        with os.fdopen(fd, "wb") as fh:
            while chunk := await upload.read(1 << 20):
                size += len(chunk)
                if size > limit:
                    raise HTTPException(413, f"{shown}: the file is more than the limit of {limit_mb}", headers=_CLOSE)
                fh.write(chunk)
    except BaseException:
        path.unlink(missing_ok=True)
        raise
    finally:
        await upload.close()
    return path


def _plotly_js() -> Path | None:
    """plotly.js as shipped inside the installed ``plotly`` Python package."""
    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        return None
    for folder in spec.submodule_search_locations:
        path = Path(folder) / "package_data" / "plotly.min.js"
        if path.is_file():
            return path
    return None


def serve(host: str = "127.0.0.1", port: int = 8000, **app_options) -> int:
    """Serve the page until interrupted (``pacing serve``).

    The socket is bound here, so a port in use is one clear line
    (`InputError`), and ``--port 0`` picks a free port; the address is
    printed on stdout once it is listening.
    """
    import socket
    import sys

    import uvicorn

    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(128)
    except (OSError, OverflowError) as exc:  # in use, no such address, port beyond 65535
        sock.close()
        raise InputError(f"cannot listen on {host}:{port} ({getattr(exc, 'strerror', None) or exc})") from None
    sock.set_inheritable(True)
    bound = sock.getsockname()[1]
    shown = f"[{host}]" if family == socket.AF_INET6 else host
    print(f"pacing: serving on http://{shown}:{bound}/ (Ctrl-C stops)", flush=True)
    if host not in ("127.0.0.1", "localhost", "::1"):
        print(f"pacing: warning: listening on {host}, not only this machine: anyone who can reach it can run solves",
              file=sys.stderr, flush=True)
    config = uvicorn.Config(create_app(**app_options), log_level="info", access_log=False)
    server = uvicorn.Server(config)
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
    return 0


__all__ = ["create_app", "serve", "RIDER_FIELDS", "EXPORT_FIELDS", "DOWNLOADS", "MAX_UPLOAD_BYTES", "bundled_tracks",
           "display_name", "safe_suffix"]
