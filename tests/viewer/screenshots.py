"""The README's pictures of `dextag view`: each input served by the CLI, loaded in headless Chromium at full
resolution, moved to a frame, and saved as a palette PNG.

    python tests/viewer/screenshots.py --dataset pen.h5 --reference pen_refs.h5 --run RUN --out docs/viewer

(`RUN` holds rollouts from `dextag eval RUN --rollouts N`.) Each input's frame is `--at` times its last frame.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from PIL import Image
from playwright.sync_api import sync_playwright

from viewer_page import HIDE_NOTICES, VIEWPORT, ViewProcess, launch

SETTLE_S = 5.0  # software WebGL: time for the last frame's render to land


def shoot(browser, path: Path, out: Path, at: float) -> None:
    view = ViewProcess(path)
    page = browser.new_page(viewport=VIEWPORT)
    try:
        page.goto(view.url)
        page.add_style_tag(content=HIDE_NOTICES)
        page.get_by_text("frame 0", exact=True).first.wait_for(timeout=600_000)
        slider = page.locator("[role=slider]").first
        frame = round(at * int(slider.get_attribute("aria-valuemax")))
        box = page.locator("input.mantine-NumberInput-input").first  # the number box beside the frame slider
        box.fill(str(frame))
        box.press("Enter")
        page.get_by_text(f"frame {frame}", exact=True).first.wait_for(timeout=600_000)
        time.sleep(SETTLE_S)
        page.screenshot(path=str(out))
        Image.open(out).convert("RGB").quantize(colors=192, method=Image.Quantize.MEDIANCUT).save(out, optimize=True)
        print(f"{out}: {path} at frame {frame} ({out.stat().st_size // 1024} KiB)", flush=True)
    finally:
        page.close()
        view.stop()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, required=True)
    ap.add_argument("--reference", type=Path, required=True)
    ap.add_argument("--run", type=Path, required=True)
    ap.add_argument("--out", type=Path, default=Path("docs/viewer"))
    ap.add_argument("--at", type=float, nargs=3, default=(0.3, 0.3, 0.93), metavar=("DATASET", "REFERENCE", "RUN"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        browser = launch(p)
        for (name, path), at in zip((("dataset", args.dataset), ("reference", args.reference), ("rollout", args.run)),
                                    args.at):
            shoot(browser, path, args.out / f"{name}.png", at)
        browser.close()


if __name__ == "__main__":
    main()
