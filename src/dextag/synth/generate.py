"""Synthetic glove datasets, end to end through the real recording format and importer.

`generate(object, n, noise, seed, out_dir)` writes n demo recordings + the calibration recordings (no
object: open hand, relaxed, half fist, fist, pinch, tripod, power) in the glove recording format via
`data.recording_gen.write_recording`. `synthesize_dataset(...)` then goes raw -> `data.calibrate`
(background = pixelwise max of the calibration maps) -> `data.importers.wuji_glove.import_recording`
(background-corrected) -> `data.store.write_dataset`. Ground truth travels as `/extras/true_*` streams of
the recording (kept for QA only): true_contact (T,5) distal pads touching, true_finger_contact (T,5) any
link, true_palm_contact (T,), true_tip_gap (T,5) m, true_wrist_pos/quat, true_object_pos/quat,
true_fingertip_pos (T,5,3) wrist frame, true_hand_q (T,20) human joints, human_hand (T,23) =
[scale, skin, pad_radius, 20 segment scales], held (T,5) the fingers meant to hold the object.
Every demo draws from `np.random.default_rng([seed, k])`: the same seed gives the same files.

Physics in the loop (`SynthConfig.physics`, on by default): the scripted plan (`DemoScripter.build`) is only
the demonstrator's intent. The human hand is driven along it in MuJoCo (`replay.simulate`: palm welded to the
planned wrist path, finger servos on the planned joints plus the grip squeeze, the object free), and the
recorded truth is the simulated palm pose, finger joints and object pose; contacts, forces and every measured
stream derive from those. A plan whose simulated object leaves the paper's limits of the planned pose on more
than `max_off_plan_share` of the frames, whose object never clears the table by `min_lift`, whose simulated truth breaks the clean-demo rules (penetration,
an off-table object touched by < 2 parts, i.e. a drop; fingertips pushed across each other), or (`require_replay`) whose recorded truth fails the
consistency replay, is a failed demonstration: it is redrawn from
`default_rng([seed, k, attempt])`, at most `max_attempts` times; if none holds, the last is kept and listed in
the summary's `physics_failed_demos`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from dextag.assets.objects import get_object
from dextag.data.calibrate import background, calibration_maps
from dextag.data.importers.wuji_glove import import_recording
from dextag.data.recording import Streams
from dextag.data.recording_gen import write_recording
from dextag.data.store import write_dataset
from dextag.errors import DextagError, ValidationError
from dextag.geometry import quat_apply, quat_conj, quat_mul, quat_slerp
from dextag.glove.layout import load_layout
from dextag.synth import noise as noise_models
from dextag.synth.config import SynthConfig
from dextag.synth.glove import GloveSensor
from dextag.synth.grasp import HandGeometry, posture
from dextag.synth.human_hand import HumanHand, HumanHandParams
from dextag.synth.object_geom import ObjectGeom
from dextag.synth.motion import PLANS
from dextag.synth.script import DemoScripter
from dextag.synth.truth import Truth, derive_truth, rejection, replays_consistently, simulate_plan
from dextag.utils.atomic import write_text_atomic

F64 = torch.float64
CALIBRATION_POSES = ("open", "relaxed", "half_fist", "fist", "pinch", "tripod", "power")


def _interp(t_src: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    flat = x.reshape(len(t_src), -1)
    out = np.stack([np.interp(t, t_src, flat[:, j]) for j in range(flat.shape[1])], 1)
    return out.reshape((len(t),) + x.shape[1:])


def _interp_quat(t_src: np.ndarray, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Slerp of (T,...,4) unit quats from times t_src to t."""
    idx = np.clip(np.searchsorted(t_src, t) - 1, 0, len(t_src) - 2)
    u = np.clip((t - t_src[idx]) / (t_src[idx + 1] - t_src[idx]), 0, 1)
    a, b = torch.as_tensor(q[idx]), torch.as_tensor(q[idx + 1])
    uu = torch.as_tensor(u).reshape((-1,) + (1,) * (q.ndim - 2)).expand(a.shape[:-1])
    return quat_slerp(a, b, uu).numpy()


def _stamps(duration: float, rate: float, rng: np.random.Generator, jitter: float = 0.1) -> np.ndarray:
    """Device stamps over [0, duration] at `rate` with a small per-sample jitter (fraction of a period)."""
    n = int(np.floor(duration * rate)) + 1
    t = np.arange(n) / rate + rng.uniform(-jitter, jitter, n) / rate
    t[0], t[-1] = 0.0, min(t[-1], duration)
    return np.sort(np.clip(t, 0.0, duration))


@dataclass
class DemoDraw:
    """The demonstration kept for one demo index, and how it was found."""

    truth: Truth
    who: int  # demonstrator
    rng: np.random.Generator  # the draw's generator, continued for the measurement noise
    attempts: int
    accepted: bool  # False: no plan held in physics within max_attempts, the last is kept
    share_on_plan: float  # of frames the simulated object was within the limits of the plan (1 without physics)
    rejections: list[str]  # why each earlier (and, if not accepted, the last) attempt failed


WORD_STREAM = 7919  # the third seed word of a `same_plan` demo's word generator


def plan_rng(seed: int, k: int, attempt: int) -> np.random.Generator:
    """Attempt 0 keeps the historic [seed, k] stream (same plans as the kinematic generator)."""
    return np.random.default_rng([seed, k] if attempt == 0 else [seed, k, attempt])


def draw_demo(seed: int, k: int, hands: list[HumanHand], geoms: list[HandGeometry], gloves: list[GloveSensor],
              obj: ObjectGeom, cfg: SynthConfig) -> DemoDraw:
    """Plan demo k, and (physics on) redraw until the plan holds in physics."""
    rejections: list[str] = []
    plans = [(k, a) for a in range(cfg.max_attempts if cfg.physics else 1)] if cfg.same_plan is None \
        else [tuple(cfg.same_plan)]
    word_rng = None if cfg.same_plan is None else np.random.default_rng([seed, k, WORD_STREAM])
    for attempt, (plan_k, plan_attempt) in enumerate(plans):
        rng = plan_rng(seed, plan_k, plan_attempt)
        who = int(rng.integers(cfg.demonstrators))
        motion = DemoScripter(hands[who], obj, cfg.fps, rng, cfg.write_letters, word_rng).build()
        share, why = 1.0, None
        if cfg.physics:
            last = attempt == len(plans) - 1  # the last plan is kept even if it fails: simulate all of it
            motion, on_plan = simulate_plan(motion, hands[who], geoms[who], obj, cfg, stop_early=not last)
            share = on_plan.share_within
            if not on_plan.passed and not last:  # the first rule of `rejection`; no truth needed to reject
                rejections.append("off_plan")
                continue
        truth = derive_truth(hands[who], geoms[who], obj, motion, gloves[who])
        if cfg.physics:
            why = rejection(on_plan, truth, cfg)
            if why is None and cfg.require_replay and not replays_consistently(truth, hands[who], obj, cfg):
                why = "not_replayable"
        if why is None:
            break
        rejections.append(why)
    return DemoDraw(truth, who, rng, attempt + 1, why is None, share, rejections)


def demo_streams(demo_id: str, obj_name: str, truth: Truth, hand: HumanHand, glove: GloveSensor,
                 ncfg: noise_models.NoiseConfig, cfg: SynthConfig, rng: np.random.Generator,
                 plan_share: float = 1.0) -> Streams:
    """Measure a true demo with every device at its own rate and noise; the truth rides along as extras."""
    m = truth.motion
    t = m.t
    dur = float(t[-1])
    # glove: tactile + EMF fingertips
    t_tac = _stamps(dur, cfg.glove.rate, rng)
    force = _interp(t, truth.force, t_tac)
    q_tac = _interp(t, m.q, t_tac)
    tactile = glove.read(force, q_tac, rng, noise_scale=ncfg.glove_noise)
    t_ft = _stamps(dur, cfg.fingertip_rate, rng)
    ft_pos, ft_quat = noise_models.fingertips(t_ft, _interp(t, truth.tip_pos, t_ft),
                                              _interp_quat(t, truth.tip_quat, t_ft), ncfg, rng)
    # tracker: the controller pose = wrist pose composed with the inverse mount transform (+ mount error)
    t_tr = _stamps(dur, cfg.tracker_rate, rng)
    w_pos, w_quat = _interp(t, m.wrist_pos, t_tr), _interp_quat(t, truth.wrist_quat, t_tr)
    mount = np.asarray(cfg.controller_to_wrist_pos) + rng.normal(0, 1, 3) / np.sqrt(3) * ncfg.wrist_bias
    mount_q = noise_models.perturb_quat(np.array([1.0, 0, 0, 0]), ncfg.wrist_rot_bias, rng)
    c_quat = quat_mul(torch.as_tensor(w_quat), quat_conj(torch.as_tensor(mount_q)).expand(len(t_tr), 4))
    c_pos = torch.as_tensor(w_pos) - quat_apply(c_quat, torch.as_tensor(mount).expand(len(t_tr), 3))
    tr_pos, tr_quat = noise_models.tracker(c_pos.numpy(), c_quat.numpy(), ncfg, rng)
    # camera: object pose estimator
    t_ob = _stamps(dur, cfg.camera_rate, rng)
    ob_pos, ob_quat, ob_conf, ob_lost = noise_models.object_estimate(
        _interp(t, m.object_pos, t_ob), _interp_quat(t, truth.object_quat, t_ob), ncfg, rng)
    ob_pos[ob_lost] = np.nan
    ob_quat[ob_lost] = np.nan
    p = hand.params
    params = np.concatenate([[p.scale, p.skin, p.pad_radius], np.asarray(p.segment_scale).reshape(-1)])
    extras = {
        "phase": ("glove", t, m.phase.astype(np.int64)),
        "held": ("glove", t, m.held.astype(np.int64)),
        "true_contact": ("glove", t, truth.contact.astype(np.int64)),
        "true_finger_contact": ("glove", t, truth.finger_contact.astype(np.int64)),
        "true_palm_contact": ("glove", t, truth.palm_contact.astype(np.int64)),
        "true_tip_gap": ("glove", t, truth.tip_gap),
        "true_penetration": ("glove", t, truth.max_penetration),
        "true_object_clearance": ("glove", t, truth.object_clearance),
        "true_wrist_pos": ("glove", t, m.wrist_pos),
        "true_wrist_quat": ("glove", t, truth.wrist_quat),
        "true_object_pos": ("glove", t, m.object_pos),
        "true_object_quat": ("glove", t, truth.object_quat),
        "true_fingertip_pos": ("glove", t, truth.tip_pos),
        "true_hand_q": ("glove", t, m.q),
        "human_hand": ("glove", t, np.tile(params, (len(t), 1))),
        # share of frames the simulated object followed the planned motion (< 0.8: a failed demonstration kept)
        "plan_share": ("glove", t, np.full(len(t), plan_share)),
    }
    return Streams(demo_id=demo_id, object=obj_name, tactile_t=t_tac, tactile=tactile, fingertip_t=t_ft,
                   fingertip_pos=ft_pos, fingertip_quat=ft_quat, fingertip_conf=np.clip(rng.normal(0.95, 0.02, (len(t_ft), 5)), 0.6, 1.0),
                   tracker_t=t_tr, tracker_pos=tr_pos, tracker_quat=tr_quat, object_t=t_ob, object_pos=ob_pos,
                   object_quat=ob_quat, object_conf=ob_conf, object_lost=ob_lost, extras=extras)


def calibration_streams(demo_id: str, glove: GloveSensor, cfg: SynthConfig, ncfg: noise_models.NoiseConfig,
                        rng: np.random.Generator) -> Streams:
    """No-object recording: each CALIBRATION_POSES posture held `calibration_seconds` with a small tremor."""
    per = max(int(cfg.calibration_seconds * cfg.glove.rate), 2)
    q = np.concatenate([posture(name).numpy()[None] + rng.normal(0, 0.03, (per, 20)) for name in CALIBRATION_POSES])
    maps = glove.read(np.zeros((len(q), 24, 32)), q, rng, noise_scale=ncfg.glove_noise)
    return Streams(demo_id=demo_id, object=None, kind="calibration", tactile_t=np.arange(len(q)) / cfg.glove.rate,
                   tactile=maps)


@dataclass
class Generated:
    demos: list[Path]
    calibration: list[Path]
    seconds_per_demo: float
    truths: list[Truth] = field(default_factory=list, repr=False)
    attempts: list[int] = field(default_factory=list)  # plans drawn per demo
    accepted: list[bool] = field(default_factory=list)  # per demo: a plan held in physics
    share_on_plan: list[float] = field(default_factory=list)
    rejections: list[str] = field(default_factory=list)  # every failed attempt's reason

    def physics_summary(self) -> dict:
        failed = [p.stem for p, ok in zip(self.demos, self.accepted) if not ok]
        return {"plan_acceptance_rate": round(sum(self.accepted) / max(sum(self.attempts), 1), 3),
                "attempts_per_demo": round(float(np.mean(self.attempts)), 2), "max_attempts_used": max(self.attempts),
                "rejections": {r: self.rejections.count(r) for r in sorted(set(self.rejections))},
                "physics_failed_demos": failed}


@dataclass
class _Context:
    """What every demo of a dataset shares (deterministic from the seed: each worker process rebuilds it)."""

    object_name: str
    noise: str
    seed: int
    out: Path
    cfg: SynthConfig
    obj: ObjectGeom
    hands: list[HumanHand]
    gloves: list[GloveSensor]
    geoms: list[HandGeometry]
    ncfg: noise_models.NoiseConfig

    @classmethod
    def build(cls, object_name: str, noise: str, seed: int, out: Path, cfg: SynthConfig) -> "_Context":
        torch.set_num_threads(1)  # small tensors: threads only add contention on a shared CPU
        obj = ObjectGeom.from_spec(object_name, get_object(object_name))
        root = np.random.default_rng([seed, 1 << 20])
        hands = [HumanHand.build(HumanHandParams.sample(root)) for _ in range(cfg.demonstrators)]
        gloves = [GloveSensor.build(h, cfg.glove, np.random.default_rng([seed, 1 << 21])) for h in hands]
        return cls(object_name, noise, seed, out, cfg, obj, hands, gloves, [HandGeometry.of(h) for h in hands],
                   noise_models.noise_config(noise))

    @property
    def key(self) -> str:
        """What a kept demo must have been drawn with to be reused on resume."""
        import hashlib
        import json

        cfg = json.dumps(dataclasses.asdict(self.cfg), sort_keys=True, default=str)
        return f"{self.object_name}/{self.noise}/{self.seed}/{hashlib.sha256(cfg.encode()).hexdigest()[:16]}"

    def demo(self, k: int, keep_truth: bool = False) -> tuple[Path, DemoDraw]:
        """Draw, measure and write demo k (its randomness comes from [seed, k, attempt] only). A demo whose
        recording and draw record (`<id>.draw.json`, written last) are already in `out` is not drawn again, so an
        interrupted run resumes where it stopped."""
        import json

        demo_id = f"{self.object_name}_{self.seed:03d}_{k:04d}"
        path, record = self.out / f"{demo_id}.{self.cfg.fmt}", self.out / f"{demo_id}.draw.json"
        if not keep_truth and path.exists() and record.exists():
            try:
                done = json.loads(record.read_text())
                if done["key"] != self.key:
                    raise KeyError("key")  # drawn with other settings: draw again
                return path, DemoDraw(None, done["who"], None, done["attempts"], done["accepted"], done["share_on_plan"],
                                      done["rejections"])
            except (OSError, KeyError, json.JSONDecodeError):
                pass  # a damaged record: draw the demo again
        d = draw_demo(self.seed, k, self.hands, self.geoms, self.gloves, self.obj, self.cfg)
        streams = demo_streams(demo_id, self.object_name, d.truth, self.hands[d.who], self.gloves[d.who], self.ncfg,
                               self.cfg, d.rng, d.share_on_plan)
        path = write_recording(path, streams, self.cfg.fmt)
        write_text_atomic(record, json.dumps({"key": self.key, "who": d.who, "attempts": d.attempts, "accepted": d.accepted,
                                              "share_on_plan": d.share_on_plan, "rejections": d.rejections}))
        if not keep_truth:
            d = dataclasses.replace(d, truth=None, rng=None)  # what goes back to the parent stays small
        return path, d


_WORKER: _Context | None = None


def _worker_init(*args) -> None:
    global _WORKER
    _WORKER = _Context.build(*args)


def _worker_demo(k: int) -> tuple[Path, DemoDraw]:
    return _WORKER.demo(k)


def generate(object_name: str, n: int, noise: str, seed: int, out_dir: str | Path, cfg: SynthConfig = SynthConfig(),
             progress: bool = True, keep_truth: bool = False, workers: int = 1) -> Generated:
    """Write n demo recordings and one calibration recording per demonstrator under `out_dir`.

    `workers` > 1 draws the demos in that many processes; every demo depends on [seed, k] only, so the files are
    the same for any number of workers."""
    if object_name not in PLANS:
        raise DextagError(f"--object: expected one of {', '.join(PLANS)}, found {object_name!r}")
    if n < 1:
        raise DextagError(f"--n: expected a positive number of demos, found {n}")
    if workers < 1:
        raise DextagError(f"--workers: expected >= 1, found {workers}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ctx = _Context.build(object_name, noise, seed, out, cfg)
    cal_paths = [write_recording(out / f"calib_{k}.{cfg.fmt}",
                                 calibration_streams(f"calib_{k}", ctx.gloves[k], cfg, ctx.ncfg,
                                                     np.random.default_rng([seed, 1 << 22, k])), cfg.fmt)
                 for k in range(cfg.demonstrators)]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, desc=f"synth {object_name}", unit="demo")
    t0 = time.perf_counter()
    results: dict[int, tuple[Path, DemoDraw]] = {}
    if workers == 1 or n == 1 or keep_truth:
        for k in range(n):
            results[k] = ctx.demo(k, keep_truth)
            bar and bar.update()
    else:
        import concurrent.futures as cf
        import multiprocessing as mp

        with cf.ProcessPoolExecutor(max_workers=min(workers, n), mp_context=mp.get_context("spawn"),
                                    initializer=_worker_init, initargs=(object_name, noise, seed, out, cfg)) as pool:
            futures = {pool.submit(_worker_demo, k): k for k in range(n)}
            for fut in cf.as_completed(futures):
                results[futures[fut]] = fut.result()
                bar and bar.update()
    if bar is not None:
        bar.close()
    draws = [results[k][1] for k in range(n)]
    return Generated([results[k][0] for k in range(n)], cal_paths, (time.perf_counter() - t0) / n,
                     [d.truth for d in draws] if keep_truth else [], [d.attempts for d in draws],
                     [d.accepted for d in draws], [round(d.share_on_plan, 3) for d in draws],
                     [r for d in draws for r in d.rejections])


def synthesize_dataset(object_name: str, n: int, noise: str, seed: int, out: str | Path, work_dir: str | Path,
                       cfg: SynthConfig = SynthConfig(), progress: bool = True, workers: int = 1) -> dict:
    """generate -> calibrate -> import -> one HDF5 dataset at `out`. Returns a summary dict."""
    t0 = time.perf_counter()
    gen = generate(object_name, n, noise, seed, work_dir, cfg, progress, workers=workers)
    summary = import_raw(gen.demos, gen.calibration, out, noise, seed)
    summary.update({"object": object_name, "n_recordings": n, "noise": noise, "seed": seed, "physics": cfg.physics,
                    **gen.physics_summary(), "workers": workers,
                    "seconds_per_demo_generation": round(gen.seconds_per_demo, 3),
                    "seconds_total": round(time.perf_counter() - t0, 2)})
    return summary


def import_raw(demo_paths, calibration_paths, out: str | Path, noise: str = "", seed: int = 0) -> dict:
    """Calibrate + import raw recordings into one dataset. Demos the schema rejects (e.g. a short piece left
    after a long stream gap) are dropped and listed in the summary instead of failing the whole dataset."""
    layout = load_layout()
    bg = background(calibration_maps(calibration_paths), layout.valid)
    demos, report = [], []
    for path in demo_paths:
        for demo in import_recording(path, background=bg, report=report):
            demo.source = "synthetic"
            demos.append(demo)
    calibration = {"method": "pixelwise max of no-object calibration recordings (synthetic)",
                   "poses": ",".join(CALIBRATION_POSES), "noise": noise, "seed": seed}
    dropped: list[str] = []
    for _ in range(3):
        try:
            write_dataset(out, demos, background=bg, calibration=calibration)
            break
        except ValidationError as err:
            bad = {d.demo_id for d in demos if any(f":{d.demo_id}/" in p or f":{d.demo_id}:" in p for p in err.problems)}
            if not bad:
                raise
            dropped += [f"{p}" for p in err.problems]
            demos = [d for d in demos if d.demo_id not in bad]
    return {"out": str(out), "n_demos": len(demos), "dropped": dropped, "import_report": report}
