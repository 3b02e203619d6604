"""`dextag view` on a dataset, a reference file and a run, loaded in headless Chromium (Debian's package).

The page is driven like a user would (the slider by keyboard, play, the step buttons); the scene is checked on
viser's server side. `DEXTAG_VIEWER_SCREENSHOTS=DIR` also writes each view's screenshot into DIR (the README's
pictures: `docs/viewer_*.png`).
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from dextag import cli
from dextag.data.fixtures import example_demo
from dextag.data.store import write_dataset
from dextag.retarget.reference import retarget_dataset
from dextag.viewer.app import Viewer
from dextag.viewer.episodes import Source
from test_viewer_rollouts import record_run

CHROMIUM = Path("/usr/bin/chromium")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
T = 40  # frames of the fixture demos


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    root = tmp_path_factory.mktemp("view")
    write_dataset(root / "demos.h5", [example_demo(f"d{i}", T=T, seed=i) for i in range(2)])
    retarget_dataset(root / "demos.h5", root / "refs.h5", progress=False)
    return {"dataset": root / "demos.h5", "reference": root / "refs.h5", "run": root / "run"}


@pytest.fixture
def browser(tmp_path):
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (`apt-get install -y chromium chromium-driver`; .ci/run does)")
    playwright = pytest.importorskip("playwright.sync_api", reason="playwright (the dev extra) is not installed")
    with playwright.sync_playwright() as p:
        context = p.chromium.launch_persistent_context(tmp_path / "profile", executable_path=str(CHROMIUM), args=FLAGS,
                                                       headless=True, viewport={"width": 1200, "height": 760})
        yield context.new_page()
        context.close()


# per input: nodes that must be in the scene, nodes that must not, and the node whose pose the slider moves
EXPECTED = {
    "dataset": ({"/robot/object", "/world/table", "/maps/raw", "/maps/calibrated", "/points/human fingertips",
                 "/human/wrist"}, {"/robot/link1", "/ghost/object"}),
    "reference": ({"/robot/link1", "/robot/right_palm_link", "/robot/right_finger1_link4", "/robot/object",
                   "/maps/calibrated", "/points/robot fingertip targets", "/lines/residual"}, {"/ghost/object"}),
    "run": ({"/robot/link1", "/robot/right_finger5_link4", "/robot/object", "/ghost/link1", "/ghost/object",
             "/maps/simulated", "/maps/reference", "/points/simulated fingertips"}, set()),
}


def wait_text(page, text: str, timeout: float = 240_000) -> None:
    page.get_by_text(text, exact=True).first.wait_for(timeout=timeout)


@pytest.mark.slow  # software-rendered WebGL: minutes per view on the shared 2-core box (not yet timed on a quiet one)
@pytest.mark.parametrize("kind", ["dataset", "reference", "run"])
def test_view_in_chromium_draws_the_scene_and_the_slider_moves_it(kind, inputs, browser, make_env, hold_refs):
    if kind == "run":
        record_run(make_env, hold_refs, inputs["run"], length=T)
    source = Source(inputs[kind])
    assert source.kind == kind
    viewer = Viewer(source, port=free_port())
    try:
        page = browser
        page.goto(f"http://127.0.0.1:{viewer.server.get_port()}/")
        wait_text(page, "frame 0")
        nodes = set(viewer.server.scene._handle_from_node_name)  # viser's server-side scene state
        must, must_not = EXPECTED[kind]
        assert must <= nodes, sorted(must - nodes)
        assert not (must_not & nodes), sorted(must_not & nodes)
        obj = viewer.server.scene._handle_from_node_name["/robot/object"]
        ep = viewer.ep
        np.testing.assert_allclose(obj.position, ep.qpos[0, 27:30], atol=1e-6)

        page.locator("[role=slider]").first.focus()  # the frame slider, by keyboard as a user would
        for _ in range(5):
            page.keyboard.press("ArrowRight")
        wait_text(page, "frame 5")
        assert viewer.t == 5
        np.testing.assert_allclose(obj.position, ep.qpos[5, 27:30], atol=1e-6)  # the scene moved to frame 5
        if kind != "run":  # the fixture's object rises 0.1 m over the demo
            assert obj.position[2] - ep.qpos[0, 29] == pytest.approx(0.1 * 5 / (T - 1), abs=1e-6)
        else:  # a rollout's label: the reference frame compared, one a step from frame 1
            wait_text(page, "reference frame: 6")

        page.get_by_role("button", name="frame ▶").click()
        wait_text(page, "frame 6")
        page.get_by_role("button", name="play").click()
        deadline = time.monotonic() + 30
        while not viewer.playing and time.monotonic() < deadline:
            time.sleep(0.05)
        viewer.run(seconds=1.0)  # playback at 1x: ~fps frames a second
        assert viewer.t > 6
        shots = os.environ.get("DEXTAG_VIEWER_SCREENSHOTS")
        if shots:
            page.get_by_role("button", name="pause").click()
            viewer.set_frame(int(0.6 * (ep.frames - 1)))
            time.sleep(2)
            page.screenshot(path=str(Path(shots) / f"viewer_{kind}.png"))
    finally:
        viewer.server.stop()


def test_cli_serves_the_page_and_prints_its_url(inputs):
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "dextag.cli", "view", str(inputs["dataset"]), "--port", str(port),
                             "--seconds", "60"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = next((ln for ln in iter(proc.stdout.readline, "") if ln.startswith("dextag view:")), "")  # after viser's banner
        assert f"http://127.0.0.1:{port}/" in line and "dataset" in line
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=30) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_bad_input_is_one_line_and_exit_2(inputs, tmp_path, capsys):
    text = tmp_path / "notes.h5"
    text.write_text("not a dataset")
    (tmp_path / "run_without_rollouts").mkdir()
    (tmp_path / "run_without_rollouts" / "config.json").write_text("{}")
    free = str(free_port())
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        cases = [([str(text), "--port", free], "notes.h5"),
                 ([str(tmp_path / "run_without_rollouts"), "--port", free], "rollouts"),
                 ([str(inputs["dataset"]), "--port", str(port)], f"--port {port}"),
                 ([str(inputs["dataset"]), "--demo", "nope", "--port", free], "--demo")]
        for argv, words in cases:
            capsys.readouterr()
            assert cli.main(["view", *argv]) == 2, argv
            err = capsys.readouterr().err.strip()
            assert len(err.splitlines()) == 1 and err.startswith("error:") and words in err, err
