"""meshcat's server for ``gaitopt show`` and HTML export: on loopback only, ending with its parent.

Why not ``meshcat.Visualizer()``'s own server: meshcat 0.3.2 starts its web server with tornado's
``listen(port)``, which listens on every interface (0.0.0.0 and ::), so anyone on the network could
watch — or drive — the viewer; and it starts the server in a new session, cleaned up only by an
``atexit`` hook, so a ``kill`` of ``gaitopt show`` left it listening. This module runs the same
server (``python -m viz.meshcat_server PARENT_PID``) with the web server on 127.0.0.1 (the zmq
socket already is) and :func:`gaitopt.lifetime.die_with_parent`; :func:`loopback_visualizer`
starts it and returns an ordinary ``meshcat.Visualizer`` connected to it.
"""

from __future__ import annotations

import atexit
import os
import re
import subprocess
import sys

import meshcat
from meshcat.visualizer import ViewerWindow

HOST = "127.0.0.1"


class LoopbackWindow(ViewerWindow):
    """A meshcat window whose server is this module's loopback server."""

    def __init__(self) -> None:  # noqa: D107 - the class says it
        proc = subprocess.Popen(
            [sys.executable, "-u", "-m", "viz.meshcat_server", str(os.getpid())],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,  # Ctrl-C in a notebook cell must not stop it; its parent does
        )
        urls = {}
        while len(urls) < 2:
            line = proc.stdout.readline().decode("utf-8", "replace")
            if not line:
                err = proc.stderr.read().decode("utf-8", "replace").strip().splitlines()
                raise RuntimeError(
                    f"the meshcat server exited at start ({err[-1] if err else 'no message'})"
                )
            if m := re.match(r"(zmq_url|web_url)=(\S+)", line.strip()):
                urls[m.group(1)] = m.group(2)
        self.server_proc, self.zmq_url, self.web_url = proc, urls["zmq_url"], urls["web_url"]
        atexit.register(_stop, proc)
        self.connect_zmq()
        print("You can open the visualizer by visiting the following URL:")
        print(self.web_url)


def loopback_visualizer() -> meshcat.Visualizer:
    """A ``meshcat.Visualizer`` with its own server on 127.0.0.1 (stop it with ``viz.close``)."""
    return meshcat.Visualizer(window=LoopbackWindow())


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
        proc.wait()


def main(argv: list[str]) -> None:
    """The server process: die with the parent, bind the web server to loopback, serve."""
    from gaitopt.lifetime import die_with_parent

    die_with_parent(int(argv[0]) if argv else None)
    import tornado.web

    listen = tornado.web.Application.listen

    def loopback_listen(self, port, address=HOST, **kwargs):
        return listen(self, port, address, **kwargs)

    tornado.web.Application.listen = loopback_listen
    from meshcat.servers import zmqserver

    sys.argv = [sys.argv[0]]
    zmqserver.main()


if __name__ == "__main__":
    main(sys.argv[1:])
