"""`dextag view PATH`: serve the viewer of a dataset (.h5), a reference file (.h5) or a run (its rollouts saved by
`dextag eval`) on a local port and print its URL; Ctrl-C stops it."""

from __future__ import annotations

import socket
from dataclasses import dataclass
from pathlib import Path

import tyro

from dextag.errors import DextagError


@dataclass
class ViewArgs:
    """A browser viewer: the 3-D scene, the glove maps and a timeline, with a time slider and playback."""

    path: tyro.conf.Positional[str]  # a dataset or reference .h5, or a run folder with RUN/eval/rollouts/
    demo: str | None = None  # the demo (a run: `<split>/<ref id>`) shown first; the page lists the others
    port: int = 8080
    host: str = "127.0.0.1"  # 0.0.0.0 serves other machines too
    seconds: float | None = None  # stop after this long (scripts); default: until Ctrl-C


def check_port(host: str, port: int) -> None:
    """DextagError unless `port` on `host` is free: viser would silently take the next free one."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server will: a closed one's TIME_WAIT is free
        try:
            s.bind((host, port))
        except OSError as err:
            raise DextagError(f"--port {port}: expected a free port on {host}, found it in use or not allowed "
                              f"({err.strerror})") from None


def main(argv: list[str]) -> int:
    args = tyro.cli(ViewArgs, args=argv)
    from dextag.viewer.app import Viewer
    from dextag.viewer.episodes import Source

    check_port(args.host, args.port)
    source = Source(Path(args.path))
    if args.demo is not None and args.demo not in source.ids:
        shown = ", ".join(source.ids[:8]) + (", …" if len(source.ids) > 8 else "")
        raise DextagError(f"{args.path}: --demo: expected one of {shown}, found {args.demo!r}")
    viewer = Viewer(source, args.host, args.port, first=args.demo)
    print(f"dextag view: {source.kind} {args.path} ({len(source.ids)} episodes) at "
          f"http://{args.host}:{viewer.server.get_port()}/  (Ctrl-C stops)", flush=True)
    try:
        viewer.run(args.seconds)
    finally:
        viewer.server.stop()
    return 0
