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
    ("Training", ["train/eval/*.png"], "Learning curve of the teacher (PPO)."),
    ("Rule-based trajectory", ["traj/*.png"], "The planned pen path for the text HELLO."),
]


def _pct(x) -> str:
    return "–" if x is None else f"{100 * x:.1f}"


def _yes(x) -> str:
    return "–" if x is None else ("**yes**" if x == 1 else "no")


def demo_summary(data: dict) -> dict:
    """The headline of a teacher evaluation (`dextag eval` JSON): pickups of teacher and replay, completions."""
    floor = data.get("replay_floor", {})
    return {"teacher_pickups": int(data.get("pickups", 0)), "floor_pickups": int(floor.get("pickups", 0)),
            "n_refs": int(data.get("references", 0)), "pickup_references": int(data.get("pickup_references", 0)),
            "teacher_completion": data["summary"]["completion"]["mean"],
            "floor_completion": floor.get("summary", {}).get("completion", {}).get("mean")}


def _per_reference(data: dict) -> list[str]:
    """Per-reference completion and what ended each episode, teacher next to the replay floor."""
    floor = {r["ref"]: r for r in data.get("replay_floor", {}).get("per_reference", [])}
    rows = data.get("per_reference", [])
    if not rows:
        return []
    lines = ["", "| reference | teacher pickup | replay pickup | teacher (%) | teacher ended by | replay floor (%) | "
             "floor ended by |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        f = floor.get(r["ref"], {})
        lines.append(f"| {r['ref']} | {_yes(r.get('pickup'))} | {_yes(f.get('pickup'))} | {_pct(r['completion'])} | "
                     f"{r.get('ended_by', '–')} | {_pct(f.get('completion'))} | {f.get('ended_by', '–')} |")
    lines += ["", "Ended by: `object_pos`: the simulated object was more than 58 mm from the reference's (in a pickup "
              "task, the reference lifted it and the simulated one stayed on the table); `object_rot`: turned more than "
              "43.7 deg away; `fingertip`: a fingertip beyond its limit; `table_force`: the hand pressed on the table "
              "harder than 50 N; `end`: the reference ran out."]
    return lines


def _eval_table(run: Path) -> list[str]:
    """Teacher rows from `dextag eval` (`train/eval/<split>.json`), student rows from `dextag distill --eval`."""
    lines = ["| policy | references | completion (%) | Obj | Hand | open-loop replay floor (%) |",
             "|---|---|---|---|---|---|"]
    verdicts: list[str] = []
    for path in sorted((run / "train" / "eval").glob("*.json")):
        data = json.loads(path.read_text())
        summ, floor = data["summary"], data.get("replay_floor", {}).get("summary", {})
        head = demo_summary(data)
        verdicts.append(f"**Pickups on the {data.get('split')} references: teacher {head['teacher_pickups']} of "
                        f"{head['n_refs']}, open-loop replay {head['floor_pickups']} of {head['n_refs']}** (the object "
                        "lifted 3 cm and carried to the end of the demo's pickup phase).")
        if "completion" in floor:
            diff = 100 * (summ["completion"]["mean"] - floor["completion"]["mean"])
            verdicts.append(f"On the {data.get('split')} references the teacher is {abs(diff):.1f} points "
                            f"{'above' if diff > 0 else 'below'} the open-loop replay floor"
                            f"{'.' if diff > 0 else ': at this budget it has not learned to beat pure kinematics.'}")
        verdicts += _per_reference(data)
        lines.append(f"| teacher ({data.get('variant')}, {data.get('task')}) | {data.get('references')} {data.get('split')} | "
                     f"{_pct(summ['completion']['mean'])} ± {_pct(summ['completion']['std'])} | "
                     f"{summ['obj']['mean']:.3f} | {summ['hand']['mean']:.3f} | "
                     f"{_pct(floor.get('completion', {}).get('mean'))} |")
    student = run / "student" / "eval_all.json"
    if student.exists():
        data = json.loads(student.read_text())
        n = len(data["student"]["per_reference"])
        for name in ("teacher", "student"):
            lines.append(f"| {name}, object-only terminations | {n} | {_pct(data[name]['mean_completion'])} | – | – | – |")
    return (lines + [""] + verdicts) if len(lines) > 2 else []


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
    evals = sorted((run / "train" / "eval").glob("*.json"))
    if evals:  # the headline as numbers (`runs/demo/summary.json`)
        write_text_atomic(run / "summary.json", json.dumps(demo_summary(json.loads(evals[0].read_text())), indent=1))
    if table:
        train = state.get("train", {}).get("command", "")
        start = (f" The teacher was fine-tuned from the committed teacher `{train.split('--init-from ')[1].split()[0]}`, "
                 "trained on other demonstrations." if "--init-from " in train else "")
        md += ["", "## Results", "", "Trajectory Completion from frame 0 of every reference (deterministic policy). "
               "The replay floor commands the retargeted reference joints open loop; a policy must beat it." + start,
               ""] + table
    if (run / "qa" / "report.md").exists():
        md += ["", "Full dataset QA report: [qa/report.md](qa/report.md)."]
    inspect = run / "inspect.md"
    if inspect.exists():
        # demote the table's own headings below this report's sections
        body = "\n".join("###" + line.lstrip("#") if line.startswith("#") else line
                         for line in inspect.read_text().strip().splitlines())
        md += ["", "## Dataset", "", body]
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
             "img{max-width:760px;width:100%;border:1px solid #ddd;margin:4px 0}code{background:#f4f4f4}")
    return f"<!doctype html><html><head><meta charset='utf-8'><title>dextag demo report</title><style>{style}</style></head><body>{body}</body></html>"
