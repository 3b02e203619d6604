"""The demo report: one markdown file (and an HTML rendering) built from what the stages wrote."""

from __future__ import annotations

import html
import json
from pathlib import Path

from dextag.utils.atomic import write_text_atomic

# (section title, glob patterns relative to the run folder, caption)
FIGURES = [
    ("The scene and the tactile sample points", ["scene.png"], "xArm7 + WUJI hand, table and object; dots = tactile sample points coloured by glove pixel."),
    ("Glove layout", ["glove_layout.png"], "24×32 glove map regions; fingertip pixel sets P_1..P_5 outlined."),
    ("Demonstrations", ["plots/*.png"], "Tactile maps over time and fingertip / wrist / object trajectories of one demo."),
    ("Dataset QA", ["qa/*.png"], "Contact timelines (tactile vs geometric gates vs truth), residuals, noise statistics."),
    ("Training", ["train/*.png", "eval/*.png"], "Learning curve and evaluation of the teacher."),
    ("Distillation", ["student/*.png"], "Student vs teacher."),
    ("Rule-based trajectory", ["traj/*.png"], "The planned pen path for the text HELLO."),
]


def _eval_table(run: Path) -> list[str]:
    lines = []
    for name, folder in (("teacher", run / "eval"), ("student", run / "student")):
        for summary in sorted(folder.glob("**/summary.json")) if folder.exists() else []:
            data = json.loads(summary.read_text())
            if not lines:
                lines += ["| policy | split | completion (%) | Obj | Hand | open-loop replay floor (%) |",
                          "|---|---|---|---|---|---|"]
            comp = data.get("completion_mean", float("nan")) * 100
            comp_sd = data.get("completion_std", float("nan")) * 100
            floor = data.get("replay_completion_mean")
            floor_s = f"{floor * 100:.1f}" if floor is not None else "–"
            lines.append(f"| {name} | {data.get('split', '?')} | {comp:.1f} ± {comp_sd:.1f} | "
                         f"{data.get('obj_mean', float('nan')):.3f} | {data.get('hand_mean', float('nan')):.3f} | {floor_s} |")
    return lines


def write_report(run: Path, state: dict) -> Path:
    run = Path(run)
    md = ["# dextag demo report", "",
          "Synthetic tactile-glove demonstrations → import → background calibration → QA → kinematic "
          "retargeting → tactile-guided PPO teacher → evaluation → DAgger student → rule-based writing "
          "trajectory. Every number below was produced by this run.", "", "## Stages", "",
          "| stage | status | seconds | command |", "|---|---|---|---|"]
    for name, info in state.items():
        md.append(f"| {name} | {info.get('status')} | {info.get('seconds', '')} | `{info.get('command', '')}` |")
    table = _eval_table(run)
    if table:
        md += ["", "## Results", ""] + table
    inspect = run / "inspect.md"
    if inspect.exists():
        md += ["", "## Dataset", "", inspect.read_text().strip()]
    for title, patterns, caption in FIGURES:
        images = sorted({p for pat in patterns for p in run.glob(pat)})
        if not images:
            continue
        md += ["", f"## {title}", "", caption, ""]
        md += [f"![{p.stem}]({p.relative_to(run).as_posix()})" for p in images]
    videos = sorted(run.glob("**/*.mp4"))
    if videos:
        md += ["", "## Rollout videos", ""] + [f"- [{v.relative_to(run).as_posix()}]({v.relative_to(run).as_posix()})" for v in videos]
    text = "\n".join(md) + "\n"
    out = run / "report.md"
    write_text_atomic(out, text)
    write_text_atomic(run / "report.html", markdown_to_html(text, videos=[v.relative_to(run).as_posix() for v in videos]))
    return out


def markdown_to_html(text: str, videos: list[str] = ()) -> str:
    try:
        import markdown

        body = markdown.markdown(text, extensions=["tables"])
    except ImportError:  # plain fallback: readable, not pretty
        body = "<pre>" + html.escape(text) + "</pre>"
    body += "".join(f'<p><video src="{html.escape(v)}" controls width="640"></video></p>' for v in videos)
    style = ("body{font-family:sans-serif;max-width:980px;margin:2em auto;line-height:1.45;color:#222}"
             "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px}"
             "img{max-width:100%;border:1px solid #ddd;margin:4px 0}code{background:#f4f4f4}")
    return f"<!doctype html><html><head><meta charset='utf-8'><title>dextag demo report</title><style>{style}</style></head><body>{body}</body></html>"
