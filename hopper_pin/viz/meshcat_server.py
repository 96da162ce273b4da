"""A Meshcat server bound to 127.0.0.1 only: ``python -m hopper_pin.viz.meshcat_server``.

Meshcat's own server binds its web port on all interfaces; this one passes ``address`` to
tornado. It prints ``zmq_url=...`` and ``web_url=...`` like Meshcat's and serves until killed,
or until its parent process ends, however it ends (SIGKILL included): Linux sends it SIGTERM
when the parent dies (``prctl(PR_SET_PDEATHSIG)``), and a watchdog thread on every system ends
it when it is re-parented.
"""

from __future__ import annotations

import os
import signal
import sys

from meshcat.servers.zmqserver import ZMQWebSocketBridge

from hopper_pin.processes import die_with_parent

HOST = "127.0.0.1"


class LoopbackBridge(ZMQWebSocketBridge):
    """Meshcat's ZMQ-websocket bridge with the web server on 127.0.0.1."""

    def make_app(self):
        app = super().make_app()
        listen = app.listen

        def listen_on_loopback(port, **kwargs):
            return listen(port, address=HOST, **kwargs)

        app.listen = listen_on_loopback
        return app


def main() -> int:
    parent = int(os.environ.get("HOPPER_MESHCAT_PARENT", os.getppid()))
    bridge = LoopbackBridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    signal.signal(signal.SIGTERM, lambda *_: bridge.ioloop.add_callback_from_signal(bridge.ioloop.stop))
    die_with_parent(parent)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
