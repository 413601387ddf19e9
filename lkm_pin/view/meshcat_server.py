"""A Meshcat server bound to one address, that exits when its parent process does.

Run by :class:`lkm_pin.view.viewer.Viewer` as ``python -m lkm_pin.view.meshcat_server``.
It is meshcat's own ``ZMQWebSocketBridge`` with three changes: the web server
listens on the given host only (meshcat's listens on every interface), it
serves the control page and its JSON interface (:mod:`lkm_pin.view.control_server`),
and a watchdog thread ends the process once its parent has gone, so that no
server outlives its owner even if the owner is killed.

On start it prints ``zmq_url=...``, ``control_zmq_url=...`` and ``web_url=...``
lines; if the port cannot be bound it prints ``error=...`` and exits with status 3.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

#: How often the watchdog checks that the parent process is alive [s].
WATCHDOG_PERIOD = 0.5
#: Largest request body the web server reads [bytes] (the control page's are < 1 KiB).
MAX_BODY = 1 << 20


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(WATCHDOG_PERIOD)
        if os.getppid() != parent:
            os._exit(0)


def main(argv: Sequence[str] | None = None) -> int:
    """Start the bridge and serve until the parent exits or the process is killed."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=None, help="web port (default: from 7000)")
    parser.add_argument("--zmq-port", type=int, default=None, help="zmq port (default: from 6000)")
    parser.add_argument("--parent", type=int, default=os.getppid())
    args = parser.parse_args(argv)
    for port in (args.port, args.zmq_port):
        if port is not None and not 1 <= port <= 65535:
            print(f"error=port {port} is not a TCP port (1..65535)", flush=True)
            return 3

    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    from .control_server import add_control

    host = args.host

    class LocalBridge(ZMQWebSocketBridge):  # type: ignore[misc]
        def make_app(self) -> Any:
            app = super().make_app()
            self.control = add_control(app, self, host)
            listen = app.listen

            def listen_on_host(port: int, **kwargs: Any) -> Any:
                return listen(port, address=host, max_body_size=MAX_BODY, **kwargs)

            app.listen = listen_on_host
            return app

    threading.Thread(target=_watch_parent, args=(args.parent,), daemon=True).start()
    zmq_url = None if args.zmq_port is None else f"tcp://{host}:{args.zmq_port}"
    try:
        bridge = LocalBridge(zmq_url=zmq_url, host=host, port=args.port)
    except OSError as exc:
        what = f"port {args.port}" if args.port is not None else "a port"
        if args.zmq_port is not None:
            what += f" or zmq port {args.zmq_port}"
        print(f"error=cannot listen on {host}, {what}: {exc.strerror or exc}", flush=True)
        return 3
    except Exception as exc:  # zmq errors for a zmq port in use
        print(f"error=cannot start the Meshcat server on {host}: {exc}", flush=True)
        return 3
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"control_zmq_url={bridge.control.url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
