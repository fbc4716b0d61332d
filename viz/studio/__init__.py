"""``gaitopt studio``: the study's tool as a local web app — parameters, animation, results, library.

Run ``gaitopt studio`` (options: :mod:`gaitopt.cli.studio`); it prints its URL and opens the browser. The
page has the study's three tabs (parameters: robot, step length TL, cost, scheme and a Solve
button; animation: the gait's meshcat walk; results: torques, joint positions and velocities and
ground reaction forces against their limits) and a library tab (open a gait library, filter by
metric ranges, show one gait, compare two side by side).

The server is the standard library's ``ThreadingHTTPServer`` (see :mod:`viz.studio.server`) on
127.0.0.1; solves run on worker threads (see :mod:`viz.studio.app`). The page is plain HTML, JS and
CSS under ``static/`` with no external resources, so it works offline.

``gaitopt studio --robot path/to/robot.toml`` (repeatable) adds the user's own robots to the
parameters tab beside the shipped ones; the library tab draws any gait, as it carries its robot.

Importing this package is light; the solver and server load when the studio starts.
"""

from __future__ import annotations

import sys
from pathlib import Path

__all__ = ["make_server", "serve"]


def make_server(
    host: str = "127.0.0.1",
    port: int = 0,
    library: str | Path | None = None,
    library_dirs: list[str | Path] | None = None,
    robots=(),
):
    """A bound studio server (:class:`viz.studio.server.StudioServer`); ``.start()``, ``.url``.

    Library requests may only read files inside ``library_dirs`` (default: ``library``'s own
    directory, else the working directory). ``robots``: the user's robots the solve tab offers
    beside the shipped ones (``robot.toml`` paths or ``Robot`` objects; see
    :func:`viz.studio.app.user_robots`)."""
    from .server import make_server as _make

    return _make(host, port, str(library) if library else None, library_dirs, robots)


def serve(
    host: str = "127.0.0.1",
    port: int = 8765,
    library: str | Path | None = None,
    open_browser: bool = True,
    library_dirs: list[str | Path] | None = None,
    robots: list[str | Path] | None = None,
) -> int:
    """Serve the studio until Ctrl-C. ``robots``: the user's ``robot.toml`` files, loaded once
    here, before the server starts (a bad file or a name already taken raises ``RobotError``)."""
    if library is not None:
        _check_library(Path(library))
    for directory in library_dirs or ():
        if not Path(directory).is_dir():
            raise FileNotFoundError(f"--library-dir {directory}: no such directory")
    from .app import user_robots

    loaded = user_robots(robots or ())
    try:
        server = make_server(host, port, library, library_dirs, loaded)
    except OSError as exc:
        raise ValueError(
            f"cannot listen on {host}:{port} ({exc.strerror or exc}); try --port 0 for a free port"
        ) from None
    from .server import is_loopback

    print(f"gaitopt studio: {server.url}  (Ctrl-C to stop)", flush=True)
    if not is_loopback(host):
        print(
            f"warning: listening on {host}: anyone who can reach it can run solves and read "
            "library files on this machine",
            file=sys.stderr,
        )
    if open_browser:
        import webbrowser

        webbrowser.open(server.url)
    server.serve_until_interrupted()
    return 0


def _check_library(path: Path) -> None:
    """Fail at start, with the file named, for a library that cannot be opened."""
    if not path.is_file():
        raise FileNotFoundError(f"no gait library file at {path}")
    try:
        from gaitopt.library.store import Library
    except ImportError:
        return  # the library tab says it is unavailable
    Library(path, readonly=True).close()
