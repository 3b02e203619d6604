"""The quality report of a dataset (`dextag data qa`, `synth.qa`): markdown, JSON and plots.

Per demo: tactile fingertip gates (max of P_i in the corrected map > 0, `tactile.maps.fingertip_gates`),
geometric gates (reference fingertip-object distance < 20 mm from the *measured* wrist, fingertip and
object poses and the object's SDF, `tactile.maps.geometric_gates`) and, for synthetic data, the true
contact of the distal pads. Reported: disagreement rates (geometric / tactile vs true, geometric vs
tactile), noise statistics (measured - true poses), background-calibration effect on non-contact
frames, retargeting residuals, clean-demo rules (penetration, support), optional physics replay (`replay`: a
function of a demo, `synth.qa.replay_summary`), and flagged demos with reasons. Writes `DIR/report.md`,
`DIR/qa.json` and PNG plots.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from dextag.assets.objects import get_object
from dextag.constants import GEOM_GATE_DISTANCE
from dextag.data.demo import Demo
from dextag.data.store import open_dataset
from dextag.errors import DextagError
from dextag.geometry import quat_apply, quat_conj
from dextag.tactile.maps import fingertip_gates, geometric_gates
from dextag.tactile.sdf import object_sdf
from dextag.utils.atomic import atomic_path, write_text_atomic
from dextag.utils.io_guard import check_output

PENETRATION_LIMIT = 0.003  # m (issue 4)
RESIDUAL_LIMIT = 0.010  # m, mean retargeted fingertip error
FINGERS = ("thumb", "index", "middle", "ring", "little")


def _rate(num: np.ndarray, den: np.ndarray) -> float | None:
    d = float(den.sum())
    return None if d == 0 else float((num & den).sum()) / d


def geometric_distance(demo, parts) -> np.ndarray:
    """(T,5) m: reference fingertip (measured wrist o measured fingertip) to the measured object surface."""
    wq = torch.as_tensor(demo.wrist_quat)[:, None].expand(-1, 5, 4)
    tips = torch.as_tensor(demo.wrist_pos)[:, None] + quat_apply(wq, torch.as_tensor(demo.fingertip_pos))
    oq = torch.as_tensor(demo.object_quat)[:, None].expand(-1, 5, 4)
    local = quat_apply(quat_conj(oq), tips - torch.as_tensor(demo.object_pos)[:, None])
    return object_sdf(parts, local).numpy()


def demo_stats(demo, parts) -> dict:
    """Gates, disagreement and noise numbers of one demo (truth-based ones only when the extras exist)."""
    ex = demo.extras
    out: dict = {"demo_id": demo.demo_id, "frames": demo.num_frames}
    geom = geometric_gates(torch.as_tensor(geometric_distance(demo, parts)), GEOM_GATE_DISTANCE).numpy()
    tac = fingertip_gates(torch.as_tensor(demo.tactile)).numpy() if demo.tactile is not None else None
    out["gates"] = {"geom": geom, "tactile": tac}
    if tac is not None:
        out["geom_vs_tactile"] = float((geom != tac).mean())
        out["geom_miss_on_tactile_contact"] = _rate(~geom, tac)
    if "true_contact" in ex:
        true = np.asarray(ex["true_contact"]).astype(bool)
        out["gates"]["true"] = true
        out["geom_miss"] = _rate(~geom, true)  # true contact, geometric label says no
        out["geom_false"] = _rate(geom, ~true)
        out["geom_disagree_on_contact"] = out["geom_miss"]
        if tac is not None:
            out["tactile_miss"] = _rate(~tac, true)
            out["tactile_false"] = _rate(tac, ~true)
    if "true_fingertip_pos" in ex:
        out["fingertip_err_mm"] = np.linalg.norm(demo.fingertip_pos - ex["true_fingertip_pos"], axis=-1).ravel() * 1000
        out["wrist_err_mm"] = np.linalg.norm(demo.wrist_pos - ex["true_wrist_pos"], axis=-1) * 1000
        out["object_err_mm"] = np.linalg.norm(demo.object_pos - ex["true_object_pos"], axis=-1) * 1000
    if "true_finger_contact" in ex and demo.tactile_raw is not None:
        none = ~np.asarray(ex["true_finger_contact"]).astype(bool).any(1) & ~np.asarray(
            ex.get("true_palm_contact", np.zeros(demo.num_frames))).astype(bool)
        raw = np.nan_to_num(demo.tactile_raw[none]).clip(0, None)
        out["noncontact_energy_raw"] = float((raw ** 2).sum())
        out["noncontact_energy_corrected"] = float((demo.tactile[none].astype(np.float64) ** 2).sum())
    if "plan_share" in ex:
        out["plan_share"] = float(np.min(ex["plan_share"]))
    if "true_penetration" in ex:
        out["max_penetration_mm"] = float(np.max(ex["true_penetration"]) * 1000)
    if "true_finger_contact" in ex and "true_object_pos" in ex:
        z = np.asarray(ex["true_object_pos"])[:, 2]
        # off the table: the object's lowest point > 2 mm above it (physical demos dip into the table and come
        # to rest on another face, so the origin height misleads); older datasets only have the origin
        lifted = (np.asarray(ex["true_object_clearance"]) > 0.002 if "true_object_clearance" in ex
                  else z > z.min() + 0.002)
        n_touch = np.asarray(ex["true_finger_contact"]).sum(1) + np.asarray(ex.get("true_palm_contact", 0))
        out["support_violations"] = int((lifted & (n_touch < 2)).sum())
    if "retarget_tip_residual" in ex:
        out["retarget_residual_mm"] = float(np.mean(ex["retarget_tip_residual"]) * 1000)
        out["arm_unreachable"] = int(np.sum(ex.get("arm_unreachable", 0)))
    return out


PLAN_SHARE_MIN = 0.8  # = synth's min share of frames on plan for an accepted demonstration


def flags(s: dict, replay: dict | None) -> list[str]:
    reasons = []
    if s.get("max_penetration_mm", 0) > PENETRATION_LIMIT * 1000:
        reasons.append(f"penetration {s['max_penetration_mm']:.1f} mm > 3 mm")
    if s.get("support_violations", 0):
        reasons.append(f"{s['support_violations']} lifted frames touched by < 2 hand parts")
    if s.get("retarget_residual_mm", 0) > RESIDUAL_LIMIT * 1000:
        reasons.append(f"retarget residual {s['retarget_residual_mm']:.1f} mm > 10 mm")
    if s.get("arm_unreachable", 0):
        reasons.append(f"{s['arm_unreachable']} arm-unreachable frames")
    if (s.get("geom_miss") or 0) > 0.5:
        reasons.append(f"geometric gate misses {100 * s['geom_miss']:.0f} % of true contacts")
    if s.get("plan_share", 1.0) < PLAN_SHARE_MIN:
        reasons.append(f"failed demonstration: the planned motion held in physics on only "
                       f"{100 * s['plan_share']:.0f} % of frames (recorded as simulated)")
    if replay is not None and not replay["passed"]:
        reasons.append(f"physics replay: object within limits on only {100 * replay['share']:.0f} % of frames")
    return reasons


def _plot_timeline(path: Path, s: dict, phase: np.ndarray, fps: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = s["gates"]
    t = np.arange(s["frames"]) / fps
    fig, axes = plt.subplots(5, 1, figsize=(10, 6), sharex=True)
    for f, ax in enumerate(axes):
        for k, (name, color, off) in enumerate((("true", "k", 2.4), ("tactile", "tab:blue", 1.2), ("geom", "tab:orange", 0.0))):
            if g.get(name) is not None:
                ax.step(t, g[name][:, f] + off, where="post", color=color, lw=1.2, label=name if f == 0 else None)
        for p in range(1, 6):
            m = phase == p
            if m.any():
                ax.axvspan(t[m][0], t[m][-1], color=f"C{p}", alpha=0.08)
        ax.set_yticks([])
        ax.set_ylabel(FINGERS[f], rotation=0, ha="right")
    axes[0].legend(loc="upper right", ncol=3, fontsize=7)
    axes[-1].set_xlabel("t (s); shaded: approach, pickup, reorient, functional, place")
    fig.suptitle(f"{s['demo_id']}: contact gates (geometric < 20 mm, tactile P_i > 0) vs true contact")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)


def _plot_hist(path: Path, series: dict[str, np.ndarray], xlabel: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.2))
    for name, v in series.items():
        v = np.asarray([x for x in v if x is not None], float)
        if len(v):
            ax.hist(v, bins=20, alpha=0.6, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("count")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)


def _mean(values) -> float | None:
    v = [x for x in values if x is not None]
    return None if not v else float(np.mean(v))


def _fmt(x, pct: bool = False, nd: int = 1) -> str:
    if x is None:
        return "—"
    return f"{100 * x:.{nd}f} %" if pct else f"{x:.{nd}f}"


def run_qa(path: Path, out: Path, n_replay: int = 0, n_plots: int = 4,
           replay: Callable[[Demo], dict] | None = None) -> dict:
    """The report of the dataset at `path` into `out`; returns its summary (`qa.json`). `replay(demo)` -> {"share",
    "passed", "pos_err_median_mm", "rot_err_median_deg"}: the physics replay of the first `n_replay` demos with
    synthetic ground truth (`synth.qa.replay_summary`; None: no replay)."""
    if n_replay > 0 and replay is None:
        raise ValueError(f"run_qa: n_replay={n_replay} needs a replay function (synth.qa.replay_summary)")
    out = check_output(out, [path], folder=True)
    created = not out.exists()
    try:
        return _report(Path(path), out, n_replay, n_plots, replay)
    except BaseException:  # a failed report leaves no folder behind that it created (its files are all ours)
        if created and out.is_dir():
            shutil.rmtree(out, ignore_errors=True)
        raise


def _report(path: Path, out: Path, n_replay: int, n_plots: int, replay: Callable[[Demo], dict] | None) -> dict:
    torch.set_num_threads(1)
    ds = open_dataset(path)
    if len(ds) == 0:
        raise DextagError(f"{path}: expected at least one demo, found none")
    out.mkdir(parents=True, exist_ok=True)
    stats, replays, plots = [], {}, []
    for k, demo in enumerate(ds):
        try:
            parts = get_object(demo.object).parts
        except DextagError as err:
            raise DextagError(f"{path}:{demo.demo_id}/@object: {err}") from None
        s = demo_stats(demo, parts)
        if k < n_replay and "human_hand" in demo.extras:
            replays[demo.demo_id] = replay(demo)
        if k < n_plots:
            name = f"timeline_{demo.demo_id}.png"
            _plot_timeline(out / name, s, demo.phase, demo.fps)
            plots.append(name)
        s["flags"] = flags(s, replays.get(demo.demo_id))
        stats.append(s)
    keys = ("geom_miss", "geom_false", "tactile_miss", "tactile_false", "geom_vs_tactile", "geom_miss_on_tactile_contact")
    agg = {k: _mean(s.get(k) for s in stats) for k in keys}
    # pooled over all (frame, finger) pairs, not averaged per demo
    pooled = {}
    if all("true" in s["gates"] for s in stats):
        true = np.concatenate([s["gates"]["true"] for s in stats])
        geom = np.concatenate([s["gates"]["geom"] for s in stats])
        pooled["geom_miss"] = _rate(~geom, true)
        pooled["geom_false"] = _rate(geom, ~true)
        if all(s["gates"]["tactile"] is not None for s in stats):
            tac = np.concatenate([s["gates"]["tactile"] for s in stats])
            pooled["tactile_miss"] = _rate(~tac, true)
            pooled["tactile_false"] = _rate(tac, ~true)
            pooled["geom_vs_tactile_on_contact"] = _rate(geom != tac, true)
    e_raw = sum(s.get("noncontact_energy_raw", 0.0) for s in stats)
    e_cor = sum(s.get("noncontact_energy_corrected", 0.0) for s in stats)
    noise = {}
    for key in ("fingertip_err_mm", "wrist_err_mm", "object_err_mm"):
        v = [s[key] for s in stats if key in s]
        if v:
            v = np.concatenate(v)
            noise[key] = {"mean": float(v.mean()), "p95": float(np.percentile(v, 95))}
    summary = {
        "file": str(path), "demos": len(stats), "pooled": pooled, "per_demo_mean": agg,
        "noncontact_energy_removed": None if e_raw == 0 else 1.0 - e_cor / e_raw, "noise": noise,
        "max_penetration_mm": max((s.get("max_penetration_mm", 0.0) for s in stats), default=None),
        "support_violation_frames": int(sum(s.get("support_violations", 0) for s in stats)),
        "retarget_residual_mm": _mean(s.get("retarget_residual_mm") for s in stats),
        "arm_unreachable_frames": int(sum(s.get("arm_unreachable", 0) for s in stats)),
        "replay": replays,
        "replay_pass_share": (float(np.mean([r["passed"] for r in replays.values()])) if replays else None),
        "flagged": {s["demo_id"]: s["flags"] for s in stats if s["flags"]},
    }
    _plot_hist(out / "disagreement.png", {"geometric miss": [s.get("geom_miss") for s in stats],
                                          "tactile miss": [s.get("tactile_miss") for s in stats]},
               "share of true-contact fingertip frames the gate misses", "per-demo gate disagreement")
    plots.append("disagreement.png")
    if noise:
        _plot_hist(out / "noise.png", {"fingertip": np.concatenate([s["fingertip_err_mm"] for s in stats if "fingertip_err_mm" in s]),
                                       "object": np.concatenate([s["object_err_mm"] for s in stats if "object_err_mm" in s])},
                   "measured - true position error (mm)", "pose noise")
        plots.append("noise.png")
    if summary["retarget_residual_mm"] is not None:
        _plot_hist(out / "retarget.png", {"mean tip residual": [s.get("retarget_residual_mm") for s in stats]},
                   "mm per demo", "retargeting fingertip residual")
        plots.append("retarget.png")
    if replays:
        _plot_hist(out / "replay.png", {"share within 58 mm / 43.7 deg": [r["share"] for r in replays.values()]},
                   "share of frames", "physics replay consistency per demo")
        plots.append("replay.png")
    write_text_atomic(out / "qa.json", json.dumps(summary, indent=1))
    write_text_atomic(out / "report.md", _markdown(summary, stats, plots))
    return summary


def _markdown(summary: dict, stats: list[dict], plots: list[str]) -> str:
    p, a = summary["pooled"], summary["per_demo_mean"]
    lines = [f"# Dataset QA: `{summary['file']}`", "", f"{summary['demos']} demos.", "",
             "## Contact gates", "",
             "Geometric gate: reference fingertip-object distance < 20 mm (measured poses). Tactile gate: "
             "max of the fingertip pixel set in the corrected map > 0. True: the distal pad touches (synthetic).", "",
             "| measure | pooled (frame x finger) | mean per demo |", "|---|---|---|"]
    for key, label in (("geom_miss", "geometric misses true contact"), ("geom_false", "geometric fires without contact"),
                       ("tactile_miss", "tactile misses true contact"), ("tactile_false", "tactile fires without contact")):
        lines.append(f"| {label} | {_fmt(p.get(key), True)} | {_fmt(a.get(key), True)} |")
    lines.append(f"| geometric != tactile on true-contact frames | {_fmt(p.get('geom_vs_tactile_on_contact'), True)} | — |")
    lines.append(f"| geometric != tactile (all frames) | — | {_fmt(a.get('geom_vs_tactile'), True)} |")
    lines += ["", "## Calibration, noise, rules", "",
              f"- background calibration removes {_fmt(summary['noncontact_energy_removed'], True)} of the "
              "non-contact tactile energy (sum of squares over frames without any true hand contact)",
              f"- max hand-object penetration (truth): {_fmt(summary['max_penetration_mm'])} mm; "
              f"lifted frames touched by < 2 parts: {summary['support_violation_frames']}"]
    for key, v in summary["noise"].items():
        lines.append(f"- {key.replace('_err_mm', '')} position error: mean {v['mean']:.1f} mm, p95 {v['p95']:.1f} mm")
    if summary["retarget_residual_mm"] is not None:
        lines.append(f"- retargeting fingertip residual (mean over demos): {summary['retarget_residual_mm']:.2f} mm; "
                     f"arm-unreachable frames: {summary['arm_unreachable_frames']}")
    if summary["replay"]:
        shares = [r["share"] for r in summary["replay"].values()]
        lines += ["", "## Physics replay", "",
                  f"{len(shares)} demos replayed on their synthetic ground truth (`synth.replay`: the human hand's "
                  "palm welded to the recorded wrist pose, finger servos on the recorded joints plus a grip squeeze, "
                  "object free): "
                  f"{100 * summary['replay_pass_share']:.0f} % of demos keep the object within 58 mm / 43.7 deg on "
                  f">= 80 % of frames; share of frames within: min {min(shares):.2f}, median {np.median(shares):.2f}, "
                  f"max {max(shares):.2f}.", "",
                  "| demo | share within | median pos err (mm) | median rot err (deg) | passed |", "|---|---|---|---|---|"]
        for k, r in summary["replay"].items():
            lines.append(f"| {k} | {r['share']:.2f} | {r['pos_err_median_mm']:.0f} | {r['rot_err_median_deg']:.0f} | "
                         f"{'yes' if r['passed'] else '**no** (flagged)'} |")
    lines += ["", "## Per demo", "", "| demo | frames | geom miss | tactile miss | penetration mm | flags |",
              "|---|---|---|---|---|---|"]
    for s in stats:
        lines.append(f"| {s['demo_id']} | {s['frames']} | {_fmt(s.get('geom_miss'), True, 0)} | "
                     f"{_fmt(s.get('tactile_miss'), True, 0)} | {_fmt(s.get('max_penetration_mm'))} | "
                     f"{'; '.join(s['flags']) or 'ok'} |")
    lines += ["", "## Plots", ""] + [f"![{name}]({name})" for name in plots]
    return "\n".join(lines) + "\n"
