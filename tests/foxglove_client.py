"""A Foxglove WebSocket client for the tests (websockets; subprotocol foxglove.sdk.v1, the one
foxglove-sdk's server accepts): it reads the server's advertisements, subscribes to every channel
whose topic a predicate wants (also channels advertised later) and collects the message data
(binary opcode 0x01: u8 op, u32 subscription id, u64 log time, payload; little endian)."""
from __future__ import annotations

import asyncio
import json
import struct
import threading
import time
from collections.abc import Callable


class FoxgloveClient:
    def __init__(self, url: str, wanted: Callable[[str], bool]):
        self.url = url
        self.wanted = wanted
        self.channels: dict[int, dict] = {}           # channel id -> advertisement
        self.messages: dict[str, list] = {}          # topic -> [(log time, payload)]
        self.server_info: dict = {}
        self.error: str | None = None
        self._subs: dict[int, str] = {}               # subscription id -> topic
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=lambda: asyncio.run(self._run()), daemon=True)

    def start(self) -> FoxgloveClient:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)

    def got(self, topic: str) -> list:
        with self._lock:
            return list(self.messages.get(topic, []))

    def topics(self) -> set:
        with self._lock:
            return {c["topic"] for c in self.channels.values()}

    def wait(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.error:
                raise AssertionError(f"Foxglove client: {self.error}")
            if predicate():
                return True
            time.sleep(0.05)
        return predicate()

    async def _run(self) -> None:
        import websockets

        try:
            for _ in range(100):            # the server may still be starting
                try:
                    ws = await websockets.connect(self.url, subprotocols=["foxglove.sdk.v1"], max_size=None)
                    break
                except OSError:
                    await asyncio.sleep(0.1)
            else:
                raise ConnectionError(f"no Foxglove server at {self.url}")
            async with ws:
                assert ws.subprotocol == "foxglove.sdk.v1"
                while not self._stop.is_set():
                    try:
                        frame = await asyncio.wait_for(ws.recv(), 0.1)
                    except asyncio.TimeoutError:
                        continue
                    if isinstance(frame, bytes):
                        self._on_binary(frame)
                    else:
                        await self._on_text(ws, json.loads(frame))
        except Exception as exc:
            self.error = f"{type(exc).__name__}: {exc}"

    async def _on_text(self, ws, msg: dict) -> None:
        if msg["op"] == "serverInfo":
            self.server_info = msg
        elif msg["op"] == "advertise":
            subs = []
            with self._lock:
                for ch in msg["channels"]:
                    self.channels[ch["id"]] = ch
                    if self.wanted(ch["topic"]):
                        sid = len(self._subs) + 1
                        self._subs[sid] = ch["topic"]
                        subs.append({"id": sid, "channelId": ch["id"]})
            if subs:
                await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def _on_binary(self, frame: bytes) -> None:
        if frame[0] != 0x01:
            return
        sid, log_time = struct.unpack_from("<IQ", frame, 1)
        with self._lock:
            self.messages.setdefault(self._subs[sid], []).append((log_time, frame[13:]))
