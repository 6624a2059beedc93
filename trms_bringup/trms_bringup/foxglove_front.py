"""A front for foxglove-sdk's WebSocket server that every Foxglove client can open.

The SDK's server speaks the Foxglove WebSocket protocol under the subprotocol name ``foxglove.sdk.v1``
only, and refuses a handshake that offers only the protocol's older name, ``foxglove.websocket.v1`` (with
HTTP 400). Clients written before the SDK offer only that name: Foxglove's own ``@foxglove/ws-protocol``
client library, Foxglove Studio and Lichtblick releases of before, tools written against foxglove_bridge 0.x.
The two names stand for the same protocol (the SDK's developers say so; the frames are identical). This
front listens where the live view is asked to, and for each connection reads the client's HTTP handshake:
a client that offers ``foxglove.sdk.v1`` is passed through unchanged; one that offers only
``foxglove.websocket.v1`` has the name swapped in its request and swapped back in the server's answer, so it
gets the subprotocol it asked for. After the handshake the bytes flow unchanged in both directions.
"""

from __future__ import annotations

import asyncio
import re
import threading

__all__ = ["SubprotocolFront", "SDK", "LEGACY", "rewrite_protocols"]

SDK = "foxglove.sdk.v1"
LEGACY = "foxglove.websocket.v1"
_HEADER = re.compile(rb"^(sec-websocket-protocol[ \t]*:[ \t]*)([^\r\n]*)", re.IGNORECASE | re.MULTILINE)
MAX_HEAD_BYTES = 65536


def rewrite_protocols(head: bytes, old: str, new: str) -> tuple[bytes, list[str]]:
    """The HTTP head with ``old`` replaced by ``new`` in its Sec-WebSocket-Protocol header(s), and the names the
    header offered before."""
    offered: list[str] = []

    def swap(m: re.Match) -> bytes:
        names = [n.strip() for n in m.group(2).decode("latin-1").split(",") if n.strip()]
        offered.extend(names)
        return m.group(1) + ", ".join(new if n == old else n for n in names).encode("latin-1")

    return _HEADER.sub(swap, head), offered


class SubprotocolFront:
    """Listens on ``host``:``port`` (0: any free port, :attr:`port` then says which) and hands every connection to
    the server on 127.0.0.1:``target_port``, with the handshake's subprotocol name translated (module docstring).
    Runs in a daemon thread of its own; :meth:`stop` closes it."""

    def __init__(self, host: str, port: int, target_port: int) -> None:
        self.target_port = target_port
        self.loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self.port = 0
        self._server: asyncio.AbstractServer | None = None
        self._thread = threading.Thread(target=self._run, args=(host, port), name="foxglove-front", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None:
            raise self._error
        if not self._ready.is_set():
            raise OSError(f"the WebSocket front did not start on {host}:{port}")

    def _run(self, host: str, port: int) -> None:
        asyncio.set_event_loop(self.loop)
        try:
            self._server = self.loop.run_until_complete(asyncio.start_server(self._connection, host, port))
            self.port = self._server.sockets[0].getsockname()[1]
        except OSError as exc:
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        self.loop.run_forever()

    async def _connection(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        upstream: asyncio.StreamWriter | None = None
        try:
            original = await reader.readuntil(b"\r\n\r\n")
            swapped, offered = rewrite_protocols(original, LEGACY, SDK)
            legacy = LEGACY in offered and SDK not in offered
            head = swapped if legacy else original  # the SDK's name offered (or none: an HTTP request): unchanged
            up_reader, upstream = await asyncio.open_connection("127.0.0.1", self.target_port)
            upstream.write(head)
            await upstream.drain()
            answer = await up_reader.readuntil(b"\r\n\r\n")
            if legacy:
                answer, _ = rewrite_protocols(answer, SDK, LEGACY)
            writer.write(answer)
            await writer.drain()
            await asyncio.gather(self._pipe(reader, upstream), self._pipe(up_reader, writer))
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, ConnectionError, OSError):
            pass
        finally:
            for w in (writer, upstream):
                if w is not None:
                    w.close()

    @staticmethod
    async def _pipe(source: asyncio.StreamReader, sink: asyncio.StreamWriter) -> None:
        try:
            while data := await source.read(65536):
                sink.write(data)
                await sink.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            sink.close()

    def stop(self) -> None:
        """Stop listening and close every connection."""
        def shutdown() -> None:
            if self._server is not None:
                self._server.close()
            for task in asyncio.all_tasks(self.loop):
                task.cancel()
            self.loop.stop()

        if self.loop.is_running():
            self.loop.call_soon_threadsafe(shutdown)
            self._thread.join(5.0)
