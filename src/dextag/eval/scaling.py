"""`dextag experiment scaling`: multi-trajectory fitting on OakInk2, dextag vs the ManipTrans-style baseline.

Paper §"Scaling Multi-Trajectory Fitting on OakInk2": for each object and each n in {1, 5, 10, all},
partition the object's trajectories into groups of n, train one policy per group, evaluate each policy
**only on its own group** (`dextag eval RUN --split train`: deterministic rollouts from frame 0, both
methods scored with the same termination limits, plus the open-loop replay floor), and report mean
Trajectory Completion over trajectories, the relative change Δ from n = 1 to n = all, the
trajectory-weighted average over objects, and aggregate training hours.

Pipeline (each step is a dextag command):
    dextag data import --format oakink2 --root OAKINK2 --out oak.h5 --categories cup,spoon,stick
    dextag retarget oak.h5 --out oak_refs.h5                 # fills hand_qpos / arm_qpos
    dextag experiment scaling --refs oak_refs.h5 --objects cup,spoon,stick --n 1,5,10,all \
        --method dextag,maniptrans --budget cpu

Methods (same env factory, physics, references, learner and budget): `dextag` = the retargeter's training
config with the tactile rewards removed (`variant no_tactile`; OakInk2 has no glove signal); `maniptrans` =
the same config with exactly the fields of `dextag.rl.tasks.MANIPTRANS_FIELDS` changed (its rewards and
contact term, no tactile input, RSI span, its training terminations), trained in ManipTrans' two stages: one hand
imitator per object, pre-trained without the object on all of that object's trajectories (`imitator_key`; its
hours are reported on their own line and added to the baseline's aggregate hours), then one residual policy per
group on top of the frozen imitator. Groups: the object's references in a seeded shuffled order cut
into consecutive chunks of n (the last chunk may be smaller); identical groups (n >= count) are
trained once. Every group's result is saved as it finishes (`<out>/groups/*.json`), so a rerun resumes.

Outputs: `scaling.md` (the table, the open-loop replay floor per object, the n = 1 sanity gate: a method that does not
beat the floor at n = 1 is flagged), `scaling.csv`, `scaling.json` (`n`: the group sizes used, `rows` with
`values` / `floor` / `delta` / `hours`, `imitator_hours`), `scaling.png` (completion vs n per method and object, the
floor dashed).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import math
import random
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Callable

import torch
import tyro
from tqdm import tqdm

from dextag.data.store import open_dataset
from dextag.errors import DextagError
from dextag.eval.teacher import evaluate_run
from dextag.rl.config import TrainConfig
from dextag.rl.run_dir import CONFIG_FILE
from dextag.rl.tasks import BASELINES, DEFAULT_PRESET, config_from_argv, maniptrans_imitator
from dextag.rl.train import resume, train
from dextag.utils.atomic import atomic_path, write_text_atomic

METHODS = {"dextag": "dextag (ours)", "maniptrans": "ManipTrans-style"}  # method -> label
PAPER_TABLE = {  # Table "Scaling on OakInk2" (completion %, n = 1, 5, 10, all), for the note
    "maniptrans": {"cup": (67.8, 65.6, 58.4, 25.1), "spoon": (55.2, 51.0, 47.6, 40.4), "stick": (17.2, 7.1, 2.8, 3.1),
                   "avg": (58.5, 54.9, 49.7, 30.0)},
    "dextag": {"cup": (80.7, 78.3, 76.0, 70.1), "spoon": (58.1, 63.3, 61.7, 67.1), "stick": (43.3, 43.7, 39.6, 46.7),
               "avg": (67.5, 68.9, 66.8, 67.2)},
}


@dataclass
class ScalingConfig:
    """Options of the scaling experiment: the teacher config of every policy (any `dextag train` flag; the
    object, split and method are set per group) and the experiment's own."""

    train: Annotated[TrainConfig, tyro.conf.arg(name="")] = field(default_factory=TrainConfig)
    preset: str = DEFAULT_PRESET
    """Recipe of every policy (`dextag train --preset`): cpu | paper | smoke."""
    objects: str = "cup,spoon,stick"
    """Comma-separated objects (the demos' `object` names)."""
    n: str = "1,5,10,all"
    """Comma-separated group sizes; `all` = one group of every trajectory of the object."""
    method: str = "dextag"
    """Comma-separated methods: dextag, maniptrans."""
    max_per_object: int | None = None
    """Use at most this many trajectories per object (CPU-budget runs)."""
    out: Path = Path("results/scaling")
    """Report, CSV, JSON and per-group results."""
    runs: Path = Path("runs/scaling")
    """Training runs (checkpoints)."""

    def list(self, name: str) -> list[str]:
        return [item.strip() for item in str(getattr(self, name)).split(",") if item.strip()]


@dataclass
class GroupResult:
    """One trained policy: its group and the completion of each of its trajectories."""

    method: str
    object: str
    ids: list[str]
    completion: dict[str, float]  # id -> [0, 1]
    train_hours: float
    run: str
    floor: dict[str, float] = dataclasses.field(default_factory=dict)  # id -> open-loop replay completion


# --- pure parts: partition, aggregation, table ---------------------------------------------------------

def parse_sizes(spec: list[str]) -> list[int | str]:
    sizes: list[int | str] = []
    for item in spec:
        if item == "all":
            sizes.append("all")
            continue
        try:
            value = int(item)
        except ValueError:
            value = 0
        if value < 1:
            raise DextagError(f"--n: expected positive integers or 'all', found {item!r}")
        sizes.append(value)
    return sizes


def partition(ids: list[str], n: int | str, seed: int) -> list[list[str]]:
    """The ids in a seeded shuffled order, cut into consecutive groups of n (the last may be smaller)."""
    order = sorted(ids)
    random.Random(seed).shuffle(order)
    size = len(order) if n == "all" else int(n)
    return [order[i:i + size] for i in range(0, len(order), size)]


def group_key(method: str, obj: str, ids: list[str]) -> str:
    digest = hashlib.sha1(",".join(sorted(ids)).encode()).hexdigest()[:10]
    return f"{method}__{obj}__{len(ids)}__{digest}"


def mean_completion(groups: list[GroupResult]) -> float:
    """Mean over trajectories (each scored by its own group's policy)."""
    values = [c for g in groups for c in g.completion.values()]
    return sum(values) / len(values) if values else float("nan")


def weighted_average(per_object: dict[str, float], counts: dict[str, int]) -> float:
    """Trajectory-weighted average: sum_o N_o c_o / sum_o N_o over objects with a value."""
    pairs = [(counts[o], c) for o, c in per_object.items() if not math.isnan(c)]
    total = sum(n for n, _ in pairs)
    return sum(n * c for n, c in pairs) / total if total else float("nan")


def relative_change(first: float, last: float) -> float:
    """Δ = (last - first) / first (a fraction; the table prints %)."""
    return (last - first) / first if first else float("nan")


def floor_by_object(results: list[GroupResult], objects: list[str]) -> dict[str, float]:
    """Mean open-loop replay completion over each object's trajectories (any group's evaluation of them)."""
    out = {}
    for obj in objects:
        values = {i: c for r in results if r.object == obj for i, c in r.floor.items()}
        out[obj] = sum(values.values()) / len(values) if values else float("nan")
    return out


def build_table(results: list[GroupResult], methods: list[str], objects: list[str], sizes: list[int | str],
                counts: dict[str, int], groups_of: Callable[[str, int | str], list[list[str]]],
                extra_hours: dict[str, float] | None = None) -> list[dict]:
    """Rows {method, object ('avg' for the weighted average), values per n (fraction), floor (the open-loop replay
    completion of the row's trajectories), delta, hours per n (+ `extra_hours[method]`, e.g. the imitators)}."""
    by_key = {group_key(r.method, r.object, r.ids): r for r in results}
    floors = floor_by_object(results, objects)
    rows = []
    for method in methods:
        cells: dict[str, dict[str, float]] = {o: {} for o in objects}
        hours: dict[str, float] = {}
        for n in sizes:
            h = 0.0
            for obj in objects:
                groups = [by_key.get(group_key(method, obj, ids)) for ids in groups_of(obj, n)]
                done = [g for g in groups if g is not None]
                cells[obj][str(n)] = mean_completion(done) if len(done) == len(groups) else float("nan")
                h += sum(g.train_hours for g in done)
            hours[str(n)] = h + (extra_hours or {}).get(method, 0.0)
        for obj in objects:
            rows.append({"method": method, "object": obj, "values": cells[obj], "count": counts[obj],
                         "floor": floors[obj], "delta": _delta(cells[obj], sizes)})
        avg = {str(n): weighted_average({o: cells[o][str(n)] for o in objects}, counts) for n in sizes}
        rows.append({"method": method, "object": "avg", "values": avg, "count": sum(counts[o] for o in objects),
                     "floor": weighted_average(floors, counts), "delta": _delta(avg, sizes), "hours": hours})
    return rows


def _delta(values: dict[str, float], sizes: list[int | str]) -> float:
    return relative_change(values[str(sizes[0])], values[str(sizes[-1])]) if len(sizes) > 1 else float("nan")


def _pct(x: float) -> str:
    return "—" if math.isnan(x) else f"{100 * x:.1f}"


def format_table(rows: list[dict], sizes: list[int | str]) -> str:
    """Markdown in the paper's layout: completion (%) per object and n, Δ from the first to the last n."""
    head = "| method | object | trajectories | " + " | ".join(f"n={n}" for n in sizes) + " | Δ | replay floor |"
    lines = [head, "|" + "---|" * (len(sizes) + 5)]
    for r in rows:
        label = METHODS.get(r["method"], r["method"])
        obj = "*avg. (traj.-weighted)*" if r["object"] == "avg" else r["object"]
        delta = "—" if math.isnan(r["delta"]) else f"{100 * r['delta']:+.1f}%"
        lines.append(f"| {label} | {obj} | {r['count']} | " + " | ".join(_pct(r["values"][str(n)]) for n in sizes)
                     + f" | {delta} | {_pct(r.get('floor', float('nan')))} |")
    lines += ["", "Aggregate training hours (all groups of all objects, this machine; the baseline's include its "
              "imitators):", "",
              "| method | " + " | ".join(f"n={n}" for n in sizes) + " |", "|" + "---|" * (len(sizes) + 1)]
    for r in rows:
        if r["object"] == "avg":
            label = METHODS.get(r["method"], r["method"])
            lines.append(f"| {label} | " + " | ".join(f"{r['hours'][str(n)]:.3f}" for n in sizes) + " |")
    return "\n".join(lines)


def table_csv(rows: list[dict], sizes: list[int | str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["method", "object", "trajectories", *[f"n={n}" for n in sizes], "delta", "floor", "hours_by_n"])
    for r in rows:
        w.writerow([r["method"], r["object"], r["count"], *[f"{r['values'][str(n)]:.4f}" for n in sizes],
                    f"{r['delta']:.4f}", f"{r.get('floor', float('nan')):.4f}", json.dumps(r.get("hours", {}))])
    return buf.getvalue()


def floor_line(results: list[GroupResult], objects: list[str], counts: dict[str, int]) -> str:
    """Mean open-loop replay completion per object (the floor a policy must beat), from any group results."""
    per_object = floor_by_object(results, objects)
    avg = weighted_average(per_object, counts)
    return ("Open-loop replay floor (reference joints commanded, same limits): "
            + ", ".join(f"{o} {_pct(c)}" for o, c in per_object.items()) + f", avg {_pct(avg)}.")


def trend_note(rows: list[dict], sizes: list[int | str]) -> str:
    """Compare the measured averages' trend in n with the paper's (dextag flat, the baseline falls)."""
    out = ["Paper (L40S, full OakInk2 counts): dextag avg 67.5 / 68.9 / 66.8 / 67.2 (Δ −0.4 %), "
           "ManipTrans (WUJI) avg 58.5 / 54.9 / 49.7 / 30.0 (Δ −48.7 %): dextag flat in n, the baseline falls."]
    avgs = {r["method"]: r for r in rows if r["object"] == "avg"}
    for method, r in avgs.items():
        if math.isnan(r["delta"]):
            why = "one group size" if len(sizes) < 2 else "incomplete (missing groups)"
            out.append(f"Measured {method}: {why}, no Δ.")
            continue
        trend = "flat (|Δ| < 10 %)" if abs(r["delta"]) < 0.10 else ("falls" if r["delta"] < 0 else "rises")
        out.append(f"Measured {method}: avg " + " / ".join(_pct(r["values"][str(n)]) for n in sizes)
                   + f", Δ {100 * r['delta']:+.1f}% -> {trend}.")
    return "\n".join(out)


def floor_gate(rows: list[dict], sizes: list[int | str]) -> str:
    """The sanity gate: at the first n (1) each method's average must beat the open-loop replay floor."""
    first = str(sizes[0])
    out = []
    for r in rows:
        if r["object"] != "avg":
            continue
        value, floor = r["values"][first], r["floor"]
        if math.isnan(value) or math.isnan(floor):
            verdict = "not measured"
        else:
            verdict = ("beats the floor" if value > floor
                       else "does NOT beat the floor: investigate before reading the table")
        out.append(f"Sanity gate, n = {first}: {r['method']} avg {_pct(value)} vs replay floor {_pct(floor)} "
                   f"-> {verdict}.")
    return "\n".join(out)


def plot_scaling(rows: list[dict], sizes: list[int | str], path: Path) -> None:
    """Completion (%) vs n per method: one panel per object and the trajectory-weighted average, the replay floor
    dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objects = list(dict.fromkeys(r["object"] for r in rows))
    fig, axes = plt.subplots(1, len(objects), figsize=(3.2 * len(objects), 3.0), squeeze=False, sharey=True)
    x = list(range(len(sizes)))
    for ax, obj in zip(axes[0], objects):
        for r in (r for r in rows if r["object"] == obj):
            ax.plot(x, [100 * r["values"][str(n)] for n in sizes], marker="o",
                    label=METHODS.get(r["method"], r["method"]))
        floor = next(r["floor"] for r in rows if r["object"] == obj)
        if not math.isnan(floor):
            ax.axhline(100 * floor, color="gray", linestyle="--", label="replay floor")
        ax.set_xticks(x, [str(n) for n in sizes])
        ax.set_xlabel("trajectories per policy (n)")
        ax.set_title("avg (traj.-weighted)" if obj == "avg" else obj)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("Trajectory Completion (%)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)


# --- training and evaluation of one group --------------------------------------------------------------

def train_config(cfg: ScalingConfig, method: str, obj: str, split: Path, imitator_run: str | None = None
                 ) -> TrainConfig:
    """The TrainConfig of one group's policy: the base config on `obj`'s whole demos without tactile
    guidance (OakInk2 has no glove signal), turned into the method (`dextag.rl.tasks.BASELINES`); the
    ManipTrans residual sits on the imitator of `imitator_run`."""
    env = dataclasses.replace(cfg.train.env, object=obj, phases=(), variant="no_tactile")
    base = dataclasses.replace(cfg.train, task=obj, split=str(split), env=env)
    if method not in BASELINES:
        return base
    out = BASELINES[method](base)
    if imitator_run is not None:
        out = dataclasses.replace(out, maniptrans=dataclasses.replace(out.maniptrans, imitator_run=imitator_run))
    return out


def imitator_key(obj: str, ids: list[str]) -> str:
    return group_key("imitator", obj, ids)


def run_imitator(cfg: ScalingConfig, obj: str, ids: list[str]) -> dict:
    """Pre-train (or resume, or read back) ManipTrans' hand imitator of `obj` on `ids` (every trajectory of the
    object, hand motion only); returns {run, train_hours, ids}."""
    key = imitator_key(obj, ids)
    result_path = cfg.out / "groups" / f"{key}.json"
    if result_path.exists():
        return json.loads(result_path.read_text())
    run = cfg.runs / key
    split = run.parent / f"{key}.split.json"
    write_text_atomic(split, json.dumps({"train": ids, "eval": ids}))
    tcfg = maniptrans_imitator(train_config(cfg, "maniptrans", obj, split))
    start = time.perf_counter()
    if (run / CONFIG_FILE).exists():
        resume(run, progress=sys.stderr.isatty())
    else:
        train(tcfg, run, progress=sys.stderr.isatty())
    result = {"object": obj, "ids": list(ids), "run": str(run), "train_hours": (time.perf_counter() - start) / 3600.0}
    write_text_atomic(result_path, json.dumps(result, indent=1))
    return result


def evaluate_group(run: Path) -> tuple[dict[str, float], dict[str, float]]:
    """`dextag eval RUN --split train` (the group's own references, deterministic, from frame 0) ->
    ({id: policy completion}, {id: open-loop replay floor completion})."""
    with torch.inference_mode():  # the replay-floor rollout resets an env whose buffers were made in inference mode
        summary = evaluate_run(run, split="train", floor=True)
    policy = {r["ref"]: float(r["completion"]) for r in summary["per_reference"]}
    floor = {r["ref"]: float(r["completion"]) for r in summary.get("replay_floor", {}).get("per_reference", [])}
    return policy, floor


def run_group(cfg: ScalingConfig, method: str, obj: str, ids: list[str]) -> GroupResult:
    """Train (or resume) one group's policy, evaluate it on its group, save the result JSON."""
    key = group_key(method, obj, ids)
    result_path = cfg.out / "groups" / f"{key}.json"
    if result_path.exists():
        return GroupResult(**json.loads(result_path.read_text()))
    run = cfg.runs / key
    split = run.parent / f"{key}.split.json"
    write_text_atomic(split, json.dumps({"train": ids, "eval": ids}))
    imitator = None
    if method == "maniptrans":  # its residual sits on the object's pre-trained hand imitator
        every = reference_ids(Path(cfg.train.refs), [obj], cfg.max_per_object)[obj]
        imitator = run_imitator(cfg, obj, every)["run"]
    tcfg = train_config(cfg, method, obj, split, imitator)
    start = time.perf_counter()
    if (run / CONFIG_FILE).exists():
        resume(run, progress=sys.stderr.isatty())
    else:
        train(tcfg, run, progress=sys.stderr.isatty())
    hours = (time.perf_counter() - start) / 3600.0
    completion, floor = evaluate_group(run)
    result = GroupResult(method=method, object=obj, ids=list(ids), completion=completion, train_hours=hours,
                         run=str(run), floor=floor)
    write_text_atomic(result_path, json.dumps(dataclasses.asdict(result), indent=1))
    return result


# --- the experiment ------------------------------------------------------------------------------------

def reference_ids(refs: Path, objects: list[str], max_per_object: int | None) -> dict[str, list[str]]:
    """Retargeted reference ids per object, in dataset order."""
    ds = open_dataset(refs)
    out: dict[str, list[str]] = {o: [] for o in objects}
    for demo_id in ds.demo_ids:
        d = ds.load(demo_id)
        if d.object in out and d.is_reference:
            out[d.object].append(demo_id)
    for obj, ids in out.items():
        if not ids:
            raise DextagError(f"{refs}: expected retargeted references of {obj} (run `dextag retarget`), found none")
        if max_per_object is not None:
            out[obj] = ids[:max_per_object]
    return out


def run_experiment(cfg: ScalingConfig, runner: Callable[..., GroupResult] = run_group) -> str:
    """Every (method, object, n, group); then the report. Returns the markdown report."""
    methods = cfg.list("method")
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        raise DextagError(f"--method: expected one or more of {', '.join(METHODS)}, found {', '.join(unknown) or 'none'}")
    sizes = parse_sizes(cfg.list("n"))
    objects = cfg.list("objects")
    ids = reference_ids(Path(cfg.train.refs), objects, cfg.max_per_object)
    counts = {o: len(v) for o, v in ids.items()}
    groups_of = lambda obj, n: partition(ids[obj], n, cfg.train.seed)  # noqa: E731
    jobs, seen = [], set()
    for method in methods:
        for n in sizes:
            for obj in objects:
                for group in groups_of(obj, n):
                    key = group_key(method, obj, group)
                    if key not in seen:
                        seen.add(key)
                        jobs.append((method, obj, group))
    results = [runner(cfg, m, o, g) for m, o, g in tqdm(jobs, desc="scaling groups", file=sys.stderr)]
    imitator_hours = {}
    for obj in objects:
        path = cfg.out / "groups" / f"{imitator_key(obj, ids[obj])}.json"
        if "maniptrans" in methods and path.exists():
            imitator_hours[obj] = float(json.loads(path.read_text())["train_hours"])
    rows = build_table(results, methods, objects, sizes, counts, groups_of,
                       extra_hours={"maniptrans": sum(imitator_hours.values())})
    imitator_line = ("ManipTrans hand imitators (one per object, all its trajectories, no object), training hours: "
                     + ", ".join(f"{o} {h:.3f}" for o, h in imitator_hours.items()) + "." if imitator_hours else "")
    report = "\n\n".join([
        "# Scaling multi-trajectory fitting (OakInk2 format)",
        f"References: `{cfg.train.refs}`; objects {', '.join(f'{o} ({counts[o]})' for o in objects)}; "
        f"preset `{cfg.preset}`, budget `{cfg.train.budget}` env steps per policy, actor "
        f"{list(cfg.train.model.actor_hidden)}, actions `{cfg.train.env.action_mode}`; seed {cfg.train.seed}; "
        f"{len(jobs)} policies.",
        "Trajectory Completion (%) with n references per policy, each policy evaluated only on its own group.",
        format_table(rows, sizes), floor_line(results, objects, counts), floor_gate(rows, sizes),
        *([imitator_line] if imitator_line else []), trend_note(rows, sizes), "![completion vs n](scaling.png)"])
    cfg.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(cfg.out / "scaling.md", report + "\n")
    write_text_atomic(cfg.out / "scaling.csv", table_csv(rows, sizes))
    payload = {"config": json.loads(json.dumps(dataclasses.asdict(cfg), default=str)), "n": [str(n) for n in sizes],
               "rows": rows, "imitator_hours": imitator_hours}
    write_text_atomic(cfg.out / "scaling.json", json.dumps(payload, indent=1))
    plot_scaling(rows, sizes, cfg.out / "scaling.png")
    return report


def main(argv: list[str]) -> int:
    cfg = tyro.cli(ScalingConfig, args=argv, prog="dextag experiment scaling",
                   default=ScalingConfig(train=config_from_argv(argv)))
    print(run_experiment(cfg))
    return 0
