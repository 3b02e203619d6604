"""`dextag view` driven from headless Chromium (Debian's package, through playwright): start the CLI on a free
port, open its page, and keep the scene as the page was sent it (viser's websocket frames, decoded).

Used by test_viewer_browser.py and by screenshots.py (the README's pictures).
"""

from __future__ import annotations

import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import msgspec
import zstandard

CHROMIUM = Path("/usr/bin/chromium")
FLAGS = ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
VIEWPORT = {"width": 1200, "height": 760}
HIDE_NOTICES = ".mantine-Notifications-root { display: none !important; }"  # viser's "software WebGL" notice


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ViewProcess:
    """`dextag view PATH --port P` as a subprocess; `line` (read on first use) is the line that gives its URL."""

    def __init__(self, path: Path, seconds: float = 900):
        self.port = free_port()
        self.err = tempfile.TemporaryFile("w+")  # a file, not a pipe: nobody reads it while the server runs
        self.proc = subprocess.Popen([sys.executable, "-m", "dextag.cli", "view", str(path), "--port", str(self.port),
                                      "--seconds", str(seconds)], stdout=subprocess.PIPE, stderr=self.err, text=True)
        self._line = None

    @property
    def line(self) -> str:
        if self._line is None:  # after viser's banner
            self._line = next((ln for ln in iter(self.proc.stdout.readline, "") if ln.startswith("dextag view:")), "")
            if not self._line:
                self.proc.wait(timeout=30)
                self.err.seek(0)
                raise RuntimeError(f"dextag view exited {self.proc.returncode}: {self.err.read()[-2000:]}")
        return self._line

    @property
    def url(self) -> str:
        return self.line.split(" at ")[1].split()[0]

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=30)
        self.err.close()


def launch(playwright):
    """Debian's Chromium, headless, WebGL on SwiftShader (software)."""
    return playwright.chromium.launch(executable_path=str(CHROMIUM), args=FLAGS, headless=True)


def decode(frame: bytes) -> list[dict]:
    """The messages of one viser server -> client frame: [8 B raw size][8 B zstd size][zstd msgpack][binary buffers].
    Arrays stay placeholders ({"__binary_index": i, ...}); names, poses and GUI values are plain."""
    size, packed = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + packed], max_output_size=size)
    return msgspec.msgpack.decode(inner)["messages"]


class PageScene:
    """The scene nodes a page was sent, name -> {"type", "position", "wxyz"} (latest values), kept as frames arrive."""

    def __init__(self, page):
        self.nodes: dict[str, dict] = {}
        page.on("websocket", lambda ws: ws.on("framereceived", self._frame))

    def _frame(self, frame) -> None:
        if not isinstance(frame, bytes):
            return
        for m in decode(frame):
            name, kind = m.get("name"), m["type"]
            if name is None:
                continue
            if "props" in m:  # a node created (or replaced)
                self.nodes[name] = {"type": kind, "position": (0.0, 0.0, 0.0), "wxyz": (1.0, 0.0, 0.0, 0.0)}
            elif kind == "RemoveSceneNodeMessage":
                self.nodes.pop(name, None)
            elif kind == "SetPositionMessage" and name in self.nodes:
                self.nodes[name]["position"] = tuple(m["position"])
            elif kind == "SetOrientationMessage" and name in self.nodes:
                self.nodes[name]["wxyz"] = tuple(m["wxyz"])

    def poses(self, prefix: str) -> dict[str, tuple]:
        return {n: v["position"] + v["wxyz"] for n, v in self.nodes.items() if n.startswith(prefix)}
