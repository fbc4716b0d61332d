"""The studio's HTTP server: stdlib ``ThreadingHTTPServer``, the static page and a small JSON API.

Endpoints (JSON unless said otherwise; errors are ``{"error": message}`` with a 4xx status):

=======  ==================================  ====================================================
GET      /                                   the page (``static/index.html``)
GET      /static/<file>                      the page's JS and CSS
GET      /api/options                        robots (with reach and limits; the shipped ones,
                                             then the user's ``--robot`` files), costs, schemes,
                                             slider
POST     /api/solve                          ``{robot, step_length, cost, scheme[, style,
                                             torque_limit, friction, wait]}`` → 202 and the job
                                             (200 and the finished job with ``wait``: true or
                                             seconds); ``style``: a label's recipe, not ``cost``
GET      /api/jobs/<id>                      a job: state queued/running/done/error, gait_id,
                                             progress (IPOPT iteration, mesh, refinement round,
                                             state error; see ``Job.hear``)
GET      /api/gaits/<id>                     a gait: summary, styles, spec, metrics, trajectories
GET      /api/gaits/<id>/animation.html      its self-contained meshcat animation (HTML)
GET      /api/gaits/<id>/plots.png           its ``viz.result_plots`` figure (PNG)
GET      /api/gaits/<id>/gait.npz            its gait file (download)
GET      /api/gaits/<id>/trajectories.csv    its trajectories as CSV (gaitopt export's table)
POST     /api/library/open                   ``{path}`` → size and ranges of a library file
POST     /api/library/query                  ``{path, filters: {name: [lo, hi]}, robot, cost,
                                             scheme, success, order_by, limit}`` → entries
POST     /api/library/gait                   ``{path, id}`` → that gait, loaded into the session
POST     /api/library/add                    ``{gait, path[, create]}`` → a session gait stored
                                             in that library (its id, added, count)
POST     /api/library/stylemap               ``{path}`` → its verified gaits' style map: points
                                             (x, y, best label, scores), explained variance
=======  ==================================  ====================================================

The guards every request passes (loopback ``Host`` names, JSON bodies, errors as JSON, no CORS)
are :mod:`gaitopt.loopback`'s, shared with the viewer study's server. Library paths must lie inside
the studio's library directories (403 otherwise, the same for a file that exists and one that does
not), and no answer quotes a file's contents.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from gaitopt.loopback import ApiError, JsonHandler, LoopbackServer, is_loopback
from gaitopt.model.robot import Robot

from .app import Studio

__all__ = ["StudioHandler", "StudioServer", "is_loopback", "make_server"]

STATIC = Path(__file__).resolve().parent / "static"
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".png": "image/png",
}
_GAIT_URL = re.compile(
    r"^/api/gaits/([A-Za-z0-9_-]+)(/animation\.html|/plots\.png|/gait\.npz|/trajectories\.csv)?$"
)
_JOB_URL = re.compile(r"^/api/jobs/([A-Za-z0-9_-]+)$")


class StudioServer(LoopbackServer):
    """A loopback server holding one :class:`Studio`; ``url`` once bound."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 0,
        library: str | None = None,
        library_dirs: list[str | Path] | None = None,
        robots: Sequence[Robot | str | Path] = (),
    ):
        self.studio = Studio(library, library_dirs=library_dirs, robots=robots)
        super().__init__(host, port, StudioHandler)

    def release(self) -> None:
        self.studio.close()


class StudioHandler(JsonHandler):
    server: StudioServer
    server_version = "gaitopt-studio/0.1"
    log_name = "studio"
    who = "the studio"

    # --- routes ------------------------------------------------------------------------------
    def get(self, path: str) -> None:
        studio = self.server.studio
        if path in ("/", "/index.html"):
            return self._static("index.html")
        if path.startswith("/static/"):
            return self._static(path.removeprefix("/static/"))
        if path == "/api/options":
            return self.send_json(200, studio.options())
        if m := _JOB_URL.match(path):
            return self.send_json(200, studio.job(m.group(1)).to_json())
        if m := _GAIT_URL.match(path):
            gait_id, view = m.groups()
            if view == "/animation.html":
                return self.send_body(
                    200, studio.animation_html(gait_id), CONTENT_TYPES[".html"], cache=True
                )
            if view == "/plots.png":
                return self.send_body(200, studio.plots_png(gait_id), "image/png", cache=True)
            if view in DOWNLOADS:
                return self._download(gait_id, view)
            return self.send_json(200, studio.gait(gait_id))
        if path in POST_ROUTES:
            raise ApiError(405, f"{path} takes POST with a JSON body")
        raise ApiError(404, f"no such page or endpoint: {path}")

    def post(self, path: str) -> None:
        if path not in POST_ROUTES:
            if path == "/api/options" or _JOB_URL.match(path) or _GAIT_URL.match(path):
                raise ApiError(405, f"{path} takes GET")
            raise ApiError(404, f"no such endpoint: {path}")
        body = self.read_json()
        studio = self.server.studio
        if path == "/api/solve":
            job = studio.submit(body)
            return self.send_json(200 if job.done.is_set() else 202, job.to_json())
        handler = {
            "/api/library/open": studio.library_open,
            "/api/library/query": studio.library_query,
            "/api/library/gait": studio.library_gait,
            "/api/library/add": studio.library_add,
            "/api/library/stylemap": studio.library_stylemap,
        }[path]
        return self.send_json(200, handler(body))

    def _download(self, gait_id: str, view: str) -> None:
        """A gait file or CSV as an attachment named after the gait (``gaitopt-g3.npz``)."""
        make, content_type = DOWNLOADS[view]
        name = f"gaitopt-{gait_id}.{view.rpartition('.')[2]}"
        headers = {"Content-Disposition": f'attachment; filename="{name}"'}
        self.send_body(200, make(self.server.studio, gait_id), content_type, headers)

    def _static(self, name: str) -> None:
        if not re.fullmatch(r"[A-Za-z0-9_-]+\.[a-z]+", name):
            raise ApiError(404, f"no static file {name!r}")
        path = STATIC / name
        if not path.is_file() or path.suffix not in CONTENT_TYPES:
            raise ApiError(404, f"no static file {name!r}")
        self.send_body(200, path.read_bytes(), CONTENT_TYPES[path.suffix])


#: Download views of a gait: how each is made and its content type.
DOWNLOADS = {
    "/gait.npz": (lambda studio, gait_id: studio.gait_npz(gait_id), "application/octet-stream"),
    "/trajectories.csv": (
        lambda studio, gait_id: studio.gait_csv(gait_id),
        "text/csv; charset=utf-8",
    ),
}

POST_ROUTES = (
    "/api/solve",
    "/api/library/open",
    "/api/library/query",
    "/api/library/gait",
    "/api/library/add",
    "/api/library/stylemap",
)


def make_server(
    host: str = "127.0.0.1",
    port: int = 0,
    library: str | None = None,
    library_dirs: list[str | Path] | None = None,
    robots: Sequence[Robot | str | Path] = (),
) -> StudioServer:
    """A bound (not yet serving) studio server; port 0 picks a free port (see ``.url``);
    ``robots``: the user's robots (robot.toml paths or :class:`Robot` objects) beside the
    shipped ones."""
    return StudioServer(host, port, library, library_dirs, robots)
