"""Training of any policy kind on expert demonstrations, with EMA and evaluation.

The kind (`registry.POLICY_KINDS`) owns its network's loss and its own TrainOptions; everything else is
shared: data windows, normalization, the optimizer, EMA, held-out evaluation and the card. The budget is
wall time or steps; the learning rate follows a cosine over whichever budget runs out first. Evaluation rollouts use the
EMA weights on held-out starts (never the benchmark scenes), constraints off.
"""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from inspo_bench.core import registry
from inspo_bench.core.device import CPU, resolve_device
from inspo_bench.core.errors import UserError
from inspo_bench.core.features import describe
from inspo_bench.core.policy import PolicySpec
from inspo_bench.core.spec import SUITES_DIR, SuiteSpec, load_suite
from inspo_bench.policies.checkpoint import CHECKPOINT_DIR, load_checkpoint
from inspo_bench.policies.language import vocabulary
from inspo_bench.policies.neighbours import neighbour_windows
from inspo_bench.policies.normalize import MinMax
from inspo_bench.policies.vision import EncoderConfig
from inspo_bench.training.data import Windows, load_windows
from inspo_bench.training.evaluate import evaluate_policy, heldout_scenes
from inspo_bench.training.frames import demo_frames, rendered_rows, stores_observations

DATA_DIR = Path(__file__).resolve().parent.parent / "data"


def dataset_path(task: str, given: str = "") -> Path:
    """The demonstrations a training run (or rendering) reads: the given file, else the task's shipped one."""
    return Path(given) if given else DATA_DIR / f"{task}_demos.npz"


# Image side -> random-crop side: Diffusion Policy's 84 of 96 (Push-T), robomimic's 76 of 84 (Can), and
# LIBERO's 128 px at Diffusion Policy's ratio.
DEFAULT_CROP = {96: 84, 84: 76, 128: 112}


@dataclass
class TrainConfig:
    task: str = "pusht"
    obs: str = "state"
    kind: str = "drifting"
    dataset: str = ""
    minutes: float = 30.0
    max_steps: int = 1_000_000
    batch: int = 64  # observations per step
    options: dict[str, Any] = field(default_factory=dict)  # the policy kind's own TrainOptions
    lr: float = 3e-4
    down_dims: tuple[int, ...] = (64, 128, 256)
    encoder: dict[str, Any] = field(default_factory=dict)  # image encoder options (vision.EncoderConfig)
    eval_every: int = 1000
    eval_episodes: int = 5
    final_eval_episodes: int = 20
    seed: int = 0
    init: str = ""  # a checkpoint of the same kind and architecture to continue from (its EMA weights)
    init_encoders: str = ""  # a checkpoint of any kind whose image encoders to start from (same cameras and config)
    freeze_encoders: bool = False  # keep the image encoders as initialized; their outputs are computed once
    frame_every: int = 1  # images: render (and train on) each episode's every K-th step only (observe = 1)
    also_frames: tuple[str, ...] = ()  # images: other suites' renderings of the same rows (mixed_frames)
    device: str = CPU  # where the network trains (device.py); the data stay on the CPU, each batch moves over
    command: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


class EMA:
    """Exponential moving average of the weights with Diffusion Policy's warm-up (power 3/4)."""

    def __init__(self, net: torch.nn.Module, max_decay: float = 0.9999) -> None:
        self.shadow = copy.deepcopy(net).eval().requires_grad_(False)
        self.max_decay, self.updates = max_decay, 0

    @torch.no_grad()
    def update(self, net: torch.nn.Module) -> None:
        self.updates += 1
        decay = min(self.max_decay, 1.0 - (1.0 + self.updates) ** -0.75)
        frozen = {name for name, p in net.named_parameters() if not p.requires_grad}  # kept exactly as loaded
        for (name, s), p in zip(self.shadow.state_dict().items(), net.state_dict().values(), strict=True):
            if s.dtype.is_floating_point and name not in frozen:
                s.mul_(decay).add_(p.detach(), alpha=1.0 - decay)
            else:
                s.copy_(p)


def _continue_from(path: Path, kind: str, net_cfg: dict[str, Any],
                   net: torch.nn.Module) -> tuple[dict[str, Any], MinMax, MinMax]:
    """Load a checkpoint's weights into `net` (same kind and architecture, else a one-line error).

    Checkpoints hold EMA weights only, so a continued run starts its optimizer and EMA afresh from them.
    Returns the record for the card (the checkpoint, what its own card says it took, and that card's own
    `init`, so a chain of continued runs stays traceable) and the checkpoint's observation and action
    normalizers."""
    data, digest = load_checkpoint(path)
    if data["kind"] != kind or json.dumps(data["config"], sort_keys=True) != json.dumps(net_cfg, sort_keys=True):
        raise UserError(f"--init {path}: a {data['kind']} checkpoint of config {data['config']} cannot continue as "
                        f"{kind} with {net_cfg}")
    net.load_state_dict(data["state_dict"])
    card_path = path.with_suffix(".card.json")
    card = json.loads(card_path.read_text()) if card_path.exists() else {}
    record = {"checkpoint": path.name, "sha256": digest, "command": card.get("command"), "steps": card.get("steps"),
              "seconds": card.get("seconds"),
              "data_sha256": card.get("data", {}).get("sha256"), "init": card.get("init")}
    return record, MinMax.from_state(data["obs_norm"]), MinMax.from_state(data["act_norm"])


def _encoders_from(path: Path, net_cfg: dict[str, Any], net: torch.nn.Module, freeze: bool) -> dict[str, Any]:
    """Load the image encoders of a checkpoint of any kind into `net` (same cameras and encoder config, else a
    one-line error), so a second policy kind starts from features one kind already learned; `freeze` keeps
    them fixed (their outputs are then computed once, frozen_features). Returns the record for the card."""
    data, digest = load_checkpoint(path)
    theirs, mine = data["config"].get("vision"), net_cfg.get("vision")
    if not mine or theirs != mine:
        raise UserError(f"--init-encoders {path}: its image encoders {theirs} differ from this run's {mine}")
    encoders = {k: v for k, v in data["state_dict"].items() if k.startswith("encoders.")}
    net.load_state_dict({**net.state_dict(), **encoders})
    if freeze:
        net.encoders.requires_grad_(False)
    return {"checkpoint": path.name, "sha256": digest, "kind": data["kind"], "frozen": freeze}


@torch.no_grad()
def frozen_features(net: torch.nn.Module, frames: dict[str, torch.Tensor],
                    chunk: int = 1024) -> dict[str, torch.Tensor]:
    """Every frame's features through its frozen encoder, once, on the centre crop the policy sees at run
    time: the U-Net then trains at the speed of a state policy (without crop augmentation)."""
    features = {}
    for name, encoder in net.encoders.items():
        encoder.eval()
        rows, on = frames[name], next(encoder.parameters()).device
        features[name] = torch.cat([encoder(rows[i:i + chunk].to(on)).cpu() for i in range(0, len(rows), chunk)])
    return features


def training_suite(task: str, obs: str) -> str:
    """The suite a training run observes as and evaluates on: TASK for state, TASK_OBS for another kind, or
    TASK itself when that suite observes this kind (LIBERO-Spatial's suites are image suites)."""
    if obs == "state" and load_suite(task).obs == "state":
        return task
    if (SUITES_DIR / f"{task}_{obs}.toml").is_file() or not (SUITES_DIR / f"{task}.toml").is_file():
        return f"{task}_{obs}"
    return task if load_suite(task).obs == obs else f"{task}_{obs}"


def on_rendered_rows(windows: Windows, dataset: Path, every: int) -> Windows:
    """The windows whose observation is a rendered row, their rows renumbered as the cache's (frame_every K:
    each episode's every K-th step, which only a policy observing one step can train on)."""
    if every == 1:
        return windows
    if windows.index.shape[1] != 1:
        raise UserError(f"--frame-every {every} needs a suite observing one step (observe = 1)")
    with np.load(dataset) as data:
        rows = torch.as_tensor(rendered_rows(np.asarray(data["episode_ends"]), every))
    position = torch.full((len(windows.obs),), -1, dtype=torch.long)
    position[rows] = torch.arange(len(rows))
    keep = position[windows.index[:, 0]] >= 0
    return replace(windows, index=position[windows.index[keep]], actions=windows.actions[keep],
                   episode=windows.episode[keep])


def observation_frames(suite: SuiteSpec, spec: PolicySpec, dataset: Path, windows: Windows,
                       every: int = 1) -> dict[str, Any]:
    """Every dataset row as the suite observes it (or every `every`-th of each episode), per feature
    (F, *shape): the stored state vectors for a state suite, the re-rendered cache (frames.py) for any other;
    a language feature as its texts (F,)."""
    if stores_observations(spec.features):
        if every != 1:
            raise UserError("--frame-every is for image suites: a state suite's observations are all stored")
        if len(spec.features) != 1 or windows.obs.shape[-1] != spec.features[0].shape[0]:
            raise UserError(f"dataset {dataset.name} stores {windows.obs.shape[-1]} state values per step; suite "
                            f"'{suite.name}' observes {describe(spec.features)}")
        return {spec.features[0].name: windows.obs}
    rendered = demo_frames(suite, spec.features, dataset, every=every)
    return {name: np.asarray(array) if array.dtype.kind == "U" else torch.from_numpy(np.array(array))
            for name, array in rendered.items()}


def mixed_frames(suite: SuiteSpec, spec: PolicySpec, dataset: Path, windows: Windows, every: int,
                 also: Sequence[str]) -> tuple[dict[str, Any], int]:
    """The suite's frames of every row followed by each of the `also` suites' (the same rows rendered
    otherwise: LIBERO's rendered suite draws a distractor sphere into them), and how many renderings there
    are; a training sample takes one of them at random, so the policy learns what they have in common."""
    frames = observation_frames(suite, spec, dataset, windows, every)
    if not also:
        return frames, 1
    if stores_observations(spec.features):
        raise UserError("--also-frames is for image suites: a state suite's observations are the stored rows")
    renderings = [frames]
    for name in also:
        other = load_suite(name)
        if other.task != suite.task or other.horizons != suite.horizons or \
                describe(other.make_task().features) != describe(spec.features):
            raise UserError(f"--also-frames {name}: it must observe as '{suite.name}' does (same task, features "
                            f"and horizons)")
        renderings.append(observation_frames(other, spec, dataset, windows, every))
    joined = {name: np.concatenate([r[name] for r in renderings]) if isinstance(array, np.ndarray)
              else torch.cat([r[name] for r in renderings]) for name, array in frames.items()}
    return joined, len(renderings)


LANGUAGE_DIM = 32  # an instruction's embedding size


def language_config(spec: PolicySpec, frames: dict[str, Any]) -> dict[str, Any]:
    """The instruction encoders' part of a network config: the words of every training instruction."""
    names = [f.name for f in spec.features if f.kind == "language"]
    if not names:
        return {}
    return {"language": {"features": names, "vocab": vocabulary(str(t) for n in names for t in set(frames[n])),
                         "dim": LANGUAGE_DIM}}


def vision_config(spec: PolicySpec, encoder: dict[str, Any]) -> dict[str, Any]:
    """The image encoders' part of a network config (nothing for a state policy)."""
    images = [f for f in spec.features if f.kind == "image"]
    if not images:
        return {}
    side = min(images[0].shape[:2])
    options = {**asdict(EncoderConfig(DEFAULT_CROP.get(side, side))), **encoder}
    config = EncoderConfig.from_dict(options)
    if not 0 < config.crop <= side or len(config.widths) != len(config.blocks) or min(config.blocks) < 1:
        raise UserError(f"image encoder: need 0 < crop <= {side} and one block count >= 1 per width, got {options}")
    return {"vision": {"images": [f.name for f in images], "encoder": config.to_dict()}}


def kind_options(kind_cls: Any, options: dict[str, Any]) -> Any:
    """The kind's TrainOptions from `options`; an option the kind does not take is a one-line error."""
    try:
        return kind_cls.TrainOptions(**options)
    except TypeError:
        known = ", ".join(f.name for f in fields(kind_cls.TrainOptions)) or "none"
        raise UserError(f"policy kind '{kind_cls.kind}' takes no option among {sorted(options)} "
                        f"(its options: {known})") from None


INSTRUCTION_APART = 10.0  # one-hot scale: different instructions lie further apart than any two normalized states


def pooled_positives(states: torch.Tensor, windows: Windows, k: int,
                     texts: Sequence[np.ndarray] = ()) -> torch.Tensor | None:
    """(N, k) positive windows per window for a kind that pools them (`positives` > 1), on the normalized
    state features' history and each row's instruction (`texts`, one array per language feature), so that
    a window's positives come from demonstrations of its own instruction; None for one positive."""
    if k <= 1:
        return None
    history = [states[windows.index].flatten(1)]
    for rows in texts:
        codes = torch.as_tensor(np.unique(rows, return_inverse=True)[1].reshape(-1))
        history.append(INSTRUCTION_APART * torch.nn.functional.one_hot(codes[windows.index[:, -1]]).float())
    return neighbour_windows(torch.cat(history, dim=1), windows.episode, k)


def train(cfg: TrainConfig, out: Path | None = None,
          on_log: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    kind_cls = registry.policy_kind(cfg.kind)
    options = kind_options(kind_cls, cfg.options)
    device = resolve_device(cfg.device)
    _check_budget(cfg)
    suite_name = training_suite(cfg.task, cfg.obs)
    suite = load_suite(suite_name)
    hz = suite.horizons
    dataset = dataset_path(cfg.task, cfg.dataset)
    windows = load_windows(dataset, hz.observe, hz.predict)
    torch.manual_seed(cfg.seed)
    spec = PolicySpec(suite.make_task().features, hz.observe, hz.predict, windows.actions.shape[-1])
    frames, renderings = mixed_frames(suite, spec, dataset, windows, cfg.frame_every, cfg.also_frames)
    windows = on_rendered_rows(windows, dataset, cfg.frame_every)
    states = torch.cat([frames[f.name] for f in spec.features if f.kind == "state"], dim=-1)
    rows_per_rendering = len(states) // renderings
    states = states[:rows_per_rendering]  # the proprioception is the same in every rendering
    policy, init, encoders = _new_policy(cfg, kind_cls, spec, windows.actions, states, frames)
    actions = policy.act_norm.normalize(windows.actions)
    texts = [frames[f.name][:rows_per_rendering] for f in spec.features if f.kind == "language"]
    positives = pooled_positives(policy.obs_norm.normalize(states), windows, vars(options).get("positives", 1), texts)
    net = policy.to(device).net
    ema = EMA(net)
    params = sum(p.numel() for p in net.parameters())
    optim = torch.optim.AdamW([p for p in net.parameters() if p.requires_grad], lr=cfg.lr, weight_decay=1e-6)
    out = out or CHECKPOINT_DIR / f"{suite_name}_{cfg.kind}.pt"

    def save() -> str:
        return policy.save(out, ema.shadow)

    encoded = frozen_features(net, frames) if cfg.freeze_encoders else {}
    inputs = {k: v for k, v in frames.items() if k not in encoded}

    def loss_of(idx: torch.Tensor) -> torch.Tensor:
        rows = windows.index[idx] + rows_per_rendering * torch.randint(0, renderings, (len(idx), 1))
        target = (actions[idx] if positives is None else actions[positives[idx]]).to(device)
        obs = {k: v[rows].to(device) if torch.is_tensor(v) else v[rows.numpy()] for k, v in inputs.items()}
        cond = policy.encode(obs, {k: v[rows].to(device) for k, v in encoded.items()})
        return policy.loss(cond, target, options)

    held = heldout_scenes(cfg.task, max(cfg.eval_episodes, cfg.final_eval_episodes))

    def evaluate(episodes: int) -> float:
        return evaluate_policy(policy.with_net(ema.shadow), suite_name, held[:episodes], device)

    start = time.perf_counter()
    step, evals = _optimize(cfg, net, ema, optim, loss_of, len(actions), evaluate, save, on_log)
    seconds = time.perf_counter() - start
    digest = save()
    final = evaluate(cfg.final_eval_episodes) if cfg.final_eval_episodes else None
    card = {"checkpoint": out.name, "sha256": digest, "kind": cfg.kind, "command": cfg.command,
            "data": {"path": dataset.name, "sha256": windows.digest, "episodes": windows.episodes,
                     "windows": len(actions)},
            "steps": step, "seconds": round(seconds, 1), "parameters": params,
            "config": {**asdict(cfg), "options": asdict(options)}, "spec": spec.to_dict(),
            "evals": evals, **({"init": init} if init else {}), **({"init_encoders": encoders} if encoders else {}),
            "heldout_score": {"episodes": cfg.final_eval_episodes, "mean_task_score": final},
            "torch": torch.__version__}
    out.with_suffix(".card.json").write_text(json.dumps(card, indent=1) + "\n")
    return card


def _check_budget(cfg: TrainConfig) -> None:
    if cfg.batch < 1 or cfg.minutes <= 0:
        raise UserError("need --batch >= 1 and --minutes > 0")
    if cfg.eval_every < 0 or cfg.final_eval_episodes < 0 or (cfg.eval_every and cfg.eval_episodes < 1):
        raise UserError("need --eval-every >= 0, --final-episodes >= 0 and, with evaluations, --eval-episodes >= 1")


def _optimize(cfg: TrainConfig, net: torch.nn.Module, ema: EMA, optim: torch.optim.Optimizer,
              loss_of: Callable[[torch.Tensor], torch.Tensor], n_windows: int, evaluate: Callable[[int], float],
              save: Callable[[], str], on_log: Callable[[dict[str, Any]], None] | None) -> tuple[int, list]:
    """AdamW on random batches of windows under a warm-up and cosine schedule, until the step or time budget
    ends; the EMA weights evaluated (and saved, so progress survives) every `eval_every` steps."""
    evals: list[dict[str, float]] = []
    start, step, seen, budget = time.perf_counter(), 0, 0, cfg.minutes * 60.0
    net.train()
    while step < cfg.max_steps and time.perf_counter() - start < budget:
        progress = max(step / cfg.max_steps, (time.perf_counter() - start) / budget)
        for group in optim.param_groups:
            group["lr"] = cfg.lr * min(1.0, (step + 1) / 200) * 0.5 * (1 + math.cos(math.pi * min(progress, 1.0)))
        loss = loss_of(torch.randint(0, n_windows, (cfg.batch,)))
        optim.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        optim.step()
        ema.update(net)
        step += 1
        seen += cfg.batch
        record: dict[str, Any] = {"step": step, "loss": float(loss.detach()), "seconds": time.perf_counter() - start,
                                  "samples_per_s": seen / (time.perf_counter() - start)}
        if cfg.eval_every and step % cfg.eval_every == 0:
            record["eval_score"] = evaluate(cfg.eval_episodes)
            evals.append({"step": step, "score": record["eval_score"]})
            save()
        if on_log is not None:
            on_log(record)
    return step, evals


def _new_policy(cfg: TrainConfig, kind_cls: Any, spec: PolicySpec, actions: torch.Tensor, states: torch.Tensor,
                frames: dict[str, Any]) -> tuple[Any, dict[str, Any] | None, dict[str, Any] | None]:
    """The untrained policy with its normalizers fitted on the data, or continuing `--init` (whose
    normalization it keeps), its encoders from `--init-encoders`; with what each start came from."""
    net_cfg = {"action_dim": actions.shape[-1], "obs_dim": states.shape[-1], "observe": spec.observe,
               "predict": spec.predict, "down_dims": list(cfg.down_dims), "step_embed_dim": 64,
               **vision_config(spec, cfg.encoder), **language_config(spec, frames)}
    policy = kind_cls.untrained(spec, net_cfg, MinMax.fit(states), MinMax.fit(actions))
    init: dict[str, Any] | None = None
    if cfg.init:  # keep the normalization the weights were trained under
        init, policy.obs_norm, policy.act_norm = _continue_from(Path(cfg.init), cfg.kind, net_cfg, policy.net)
    if cfg.freeze_encoders and not cfg.init_encoders:
        raise UserError("--freeze-encoders needs --init-encoders")
    encoders = _encoders_from(Path(cfg.init_encoders), net_cfg, policy.net, cfg.freeze_encoders) \
        if cfg.init_encoders else None
    return policy, init, encoders
