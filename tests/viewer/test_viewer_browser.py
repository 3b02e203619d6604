"""`dextag view` on a dataset, a reference file and a run, each started as the CLI on a free port and loaded in
headless Chromium (Debian's package): the page is driven as a user would (the slider by keyboard, a step button,
play/pause) and the scene is checked as the page was sent it (viser's websocket frames, `viewer_page.PageScene`).

The three servers start at once and share one browser; the page renders at a quarter of its resolution per axis
(viser's `?fixedDpr`) to keep software WebGL's work small (on the loaded 2-core box the gain was within noise:
frame 0 -> frame 3 took 8-10 s either way, once 2 s at full resolution).
"""

from __future__ import annotations

import re
import socket

import numpy as np
import pytest

from dextag import cli
from dextag.data.fixtures import example_demo
from dextag.data.store import open_dataset, write_dataset
from dextag.eval.rollout_file import read_rollout
from dextag.retarget.reference import retarget_dataset
from env_fixtures import _hold_refs, _make_env
from test_viewer_rollouts import record_run
from viewer_page import CHROMIUM, VIEWPORT, PageScene, ViewProcess, free_port, launch

T = 12  # frames of the fixture demos (the rollouts: 10)
KINDS = ("dataset", "reference", "run")
FRAME = 3  # the slider is moved to this frame

# per input: nodes that must be in the scene, nodes that must not
EXPECTED = {
    "dataset": ({"/robot/object", "/world/table", "/maps/raw", "/maps/calibrated", "/points/human fingertips",
                 "/human/wrist"}, {"/robot/link1", "/ghost/object"}),
    "reference": ({"/robot/link1", "/robot/right_palm_link", "/robot/right_finger1_link4", "/robot/object",
                   "/world/table", "/maps/calibrated", "/points/robot fingertip targets", "/lines/residual"},
                  {"/ghost/object"}),
    "run": ({"/robot/link1", "/robot/right_finger5_link4", "/robot/object", "/world/table", "/ghost/link1",
             "/ghost/object", "/maps/simulated", "/maps/reference", "/points/simulated fingertips"}, set()),
}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, pen_scene, home_state):
    root = tmp_path_factory.mktemp("view")
    write_dataset(root / "demos.h5", [example_demo(f"d{i}", T=T, seed=i) for i in range(2)])
    retarget_dataset(root / "demos.h5", root / "refs.h5", progress=False)
    record_run(lambda refs, **kw: _make_env(pen_scene, refs, **kw),
               lambda m=2, length=20: _hold_refs(home_state, pen_scene, m, length), root / "run", length=T)
    return {"dataset": root / "demos.h5", "reference": root / "refs.h5", "run": root / "run"}


@pytest.fixture(scope="module")
def views(inputs):
    """`dextag view` on each input, all three started at once."""
    procs = {kind: ViewProcess(inputs[kind]) for kind in KINDS}
    yield procs
    for proc in procs.values():
        proc.stop()


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (`apt-get install -y chromium chromium-driver`; .ci/run does)")
    playwright = pytest.importorskip("playwright.sync_api", reason="playwright (the dev extra) is not installed")
    with playwright.sync_playwright() as p:
        chromium = launch(p)
        yield chromium
        chromium.close()


def object_positions(kind: str, path) -> np.ndarray:
    """(T,3) the first episode's object positions, read from the input itself."""
    if kind == "run":
        return read_rollout(sorted((path / "eval" / "rollouts" / "train").glob("*.npz"))[0])["qpos"][:, 27:30]
    data = open_dataset(path)
    return data.load(data.demo_ids[0]).object_pos


def wait_text(page, text, timeout: float = 180_000) -> None:
    page.get_by_text(text, exact=True).first.wait_for(timeout=timeout)


@pytest.mark.parametrize("kind", KINDS)
def test_view_serves_the_scene_and_the_slider_moves_it(kind, browser, inputs, views):  # no Chromium: no servers
    view = views[kind]
    assert view.line.startswith(f"dextag view: {kind} ") and view.url == f"http://127.0.0.1:{view.port}/"
    page = browser.new_page(viewport=VIEWPORT)
    scene = PageScene(page)
    try:
        page.goto(view.url + "?fixedDpr=0.25")
        wait_text(page, "frame 0")
        must, must_not = EXPECTED[kind]
        assert must <= scene.nodes.keys(), sorted(must - scene.nodes.keys())
        assert not must_not & scene.nodes.keys(), sorted(must_not & scene.nodes.keys())
        for name in must:
            if name.startswith(("/robot/", "/ghost/")):  # a body: a frame with its geoms as meshes below it
                assert scene.nodes[name]["type"] == "FrameMessage"
                assert any(n.startswith(f"{name}/geom") and v["type"] == "MeshMessage" for n, v in scene.nodes.items())
            elif name.startswith("/maps/"):
                assert scene.nodes[name]["type"] == "ImageMessage"
        expected = object_positions(kind, inputs[kind])
        np.testing.assert_allclose(scene.nodes["/robot/object"]["position"], expected[0], atol=1e-6)
        start = scene.poses("/robot/")

        thumb = page.locator("[role=slider]").first  # the frame slider, by keyboard
        for _ in range(FRAME):
            thumb.press("ArrowRight")
        wait_text(page, f"frame {FRAME}")
        np.testing.assert_allclose(scene.nodes["/robot/object"]["position"], expected[FRAME], atol=1e-6)
        moved = [n for n, pose in scene.poses("/robot/").items() if not np.allclose(pose, start[n], atol=1e-5)]
        assert moved  # the fixture demo's object rises; the rollout's hand settles
        if kind == "run":  # a rollout's label: the reference frame compared, one a step from frame 1
            wait_text(page, f"reference frame: {FRAME + 1}")

        page.get_by_role("button", name="frame ▶").click()
        wait_text(page, f"frame {FRAME + 1}")
        page.get_by_role("button", name="play").click()
        page.get_by_role("button", name="pause").wait_for(timeout=180_000)
        page.get_by_text(re.compile(rf"^frame (?!{FRAME + 1}$)\d+$")).first.wait_for(timeout=180_000)  # it plays
        page.get_by_role("button", name="pause").click()
        page.get_by_role("button", name="play").wait_for(timeout=180_000)
    finally:
        page.close()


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
                 ([str(tmp_path / "missing.h5"), "--port", free], "missing.h5"),
                 ([str(tmp_path / "run_without_rollouts"), "--port", free], "rollouts"),
                 ([str(inputs["dataset"]), "--port", str(port)], f"--port {port}"),
                 ([str(inputs["dataset"]), "--demo", "nope", "--port", free], "--demo")]
        for argv, words in cases:
            capsys.readouterr()
            assert cli.main(["view", *argv]) == 2, argv
            err = capsys.readouterr().err.strip()
            assert len(err.splitlines()) == 1 and err.startswith("error:") and words in err, err
