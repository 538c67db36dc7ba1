"""Commands that make or list data: suites, scenes, demonstrations, training."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from inspo_bench.cli import app as cli_app
from inspo_bench.cli.app import DeviceOption, app, err, out, progress_bar
from inspo_bench.core.errors import UserError
from inspo_bench.core.home import results_dir


@app.command()
def suites() -> None:
    """List the benchmark suites and their settings."""
    from inspo_bench.core.spec import list_suites, load_suite

    table = Table(title="Suites")
    for col in ("name", "task", "obs", "scenes", "observe/predict/execute", "max steps", "violation unit",
                "description"):
        table.add_column(col)
    for path in list_suites():
        s = load_suite(str(path))
        hz = s.horizons
        table.add_row(s.name, s.task, s.obs, str(s.n_scenes), f"{hz.observe}/{hz.predict}/{hz.execute}",
                      str(s.max_steps), f"{s.violation_unit:g} {s.package().length_unit}", s.description)
    out.print(table)


@app.command()
def scenes(
    suite: Annotated[str, typer.Argument(help="Suite (or its task's) name, e.g. pusht.")],
    seed: Annotated[int | None, typer.Option("--seed", help="Scene seed; omit for the suite's frozen scenes.")] = None,
    n: Annotated[int, typer.Option("--n-scenes", "--n", help="Number of scenes (--n: the old spelling).")] = 50,
    fmt: Annotated[str, typer.Option("--format", help="table | json (json prints only the scene data).")] = "table",
    workers: Annotated[int, typer.Option("--workers", help="Processes for generation.")] = 1,
) -> None:
    """Print (generating and caching if needed) a deterministic scene set."""
    from inspo_bench.core.spec import load_suite, scenes_json
    from inspo_bench.store.scenestore import check_scene_seed, frozen_scenes, generated_scenes

    if fmt not in ("table", "json"):
        raise UserError(f"--format must be table or json, got '{fmt}'")
    if n < 1 or workers < 1:
        raise UserError("--n-scenes and --workers must be at least 1")
    if seed is not None:
        check_scene_seed(seed, "--seed")
    spec = load_suite(suite)
    if seed is None:
        found, _ = frozen_scenes(spec, n)
    else:
        with progress_bar() as progress:
            bar = progress.add_task(f"scenes {spec.task} seed {seed}", total=n, info="")
            found = generated_scenes(spec.task, seed, n, workers, lambda _s: progress.advance(bar))
            progress.update(bar, completed=n)
    if fmt == "json":
        sys.stdout.write(scenes_json(spec.task, spec.scene_seed if seed is None else seed, found) + "\n")
        return
    table = Table(title=f"{spec.task} scenes ({'frozen' if seed is None else f'seed {seed}'})")
    for col in ("index", "seed", "start state", "regions"):
        table.add_column(col)
    for s in found:
        regions = "; ".join(_region_text(r.to_dict()) for r in s.regions)
        table.add_row(str(s.index), str(s.seed), ", ".join(f"{v:.1f}" for v in s.init_state), regions)
    out.print(table)


def _region_text(r: dict[str, Any]) -> str:
    c = f"({r['center'][0]:.0f}, {r['center'][1]:.0f})"
    return f"circle {c} r={r['radius']:.0f}" if r["kind"] == "circle" else \
        f"rect {c} {2 * r['half'][0]:.0f}x{2 * r['half'][1]:.0f}"


@app.command()
def demos(
    task: Annotated[str, typer.Argument(help="Task with a scripted expert, e.g. pusht.")],
    episodes: Annotated[int | None, typer.Option("--episodes", help="Expert episodes to attempt (default: the "
                                                 "task's, 200; Lift 55 as in the paper).")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Dataset seed (start states and expert noise).")] = 0,
    workers: Annotated[int, typer.Option("--workers", help="Processes.")] = 2,
    out_path: Annotated[Path | None, typer.Option("--out", help="npz path (default $INSPO_HOME/demos/...).")] = None,
    perturb: Annotated[float, typer.Option("--perturb", help="Perturb the arm's executed position commands by "
                                           "a wander of up to this std (action units) while recording the "
                                           "expert's own (DART; LIBERO-Spatial). 0: none.")] = 0.0,
    sweep: Annotated[float, typer.Option("--sweep", help="Share of the episodes with a sphere sweeping across "
                                         "the carry as in the trials, which the expert goes around; every state "
                                         "row keeps its centre, where the rendered suite draws it "
                                         "(LIBERO-Spatial). 0: none.")] = 0.0,
) -> None:
    """Generate an expert demonstration dataset and report the expert's success rate."""
    from inspo_bench.core.registry import task_package
    from inspo_bench.store import demos as demo_lib

    if episodes is None:
        episodes = task_package(task).demo_episodes
    demo_lib.check_request(task, episodes, workers, perturb, sweep)
    path = out_path or results_dir() / "demos" / f"{task}-{episodes}-seed{seed}.npz"
    stats = {"ok": 0, "n": 0}

    with progress_bar() as progress:
        bar = progress.add_task(f"demos {task}", total=episodes, info="")

        def on_episode(ep: dict[str, Any]) -> None:
            stats["n"] += 1
            stats["ok"] += int(ep["success"])
            progress.update(bar, advance=1, info=f"success {stats['ok']}/{stats['n']}")

        summary = demo_lib.generate(task, episodes, seed, workers, path, on_episode, perturb, sweep)
    out.print(f"expert success {summary['succeeded']}/{summary['attempted']} ({100 * summary['rate']:.1f}%), "
              f"{summary['steps']} steps kept, {summary['seconds']:.0f} s -> {summary['path']}")


@app.command()
def train(
    task: Annotated[str, typer.Option("--task", help="Task whose demonstrations to learn from.")] = "pusht",
    obs: Annotated[str, typer.Option("--obs", help="Observation kind.")] = "state",
    policy: Annotated[str, typer.Option("--policy", help="Policy kind: drifting | diffusion | flow "
                                        "or module:Class.")] = "drifting",
    minutes: Annotated[float, typer.Option("--minutes", help="Wall-time budget.")] = 30.0,
    steps: Annotated[int, typer.Option("--steps", help="Step budget (whichever ends first).")] = 1_000_000,
    batch: Annotated[int, typer.Option("--batch", help="Observations per step.")] = 64,
    group: Annotated[int | None, typer.Option("--group", help="Drifting: generated chunks per observation "
                                              "(G, default 8).")] = None,
    grouping: Annotated[str | None, typer.Option("--grouping", help="Drifting groups: timestep (default) | "
                                                 "chunk.")] = None,
    positives: Annotated[int | None, typer.Option("--positives", help="Drifting: positives per observation, its own "
                                                  "chunk and the nearest P-1 other demonstrations' (default 1).")]
    = None,
    option: Annotated[list[str] | None, typer.Option("--option", help="The policy kind's own training option "
                                                     "KEY=VALUE.")] = None,
    lr: Annotated[float, typer.Option("--lr", help="Peak learning rate (cosine decay).")] = 3e-4,
    dims: Annotated[str, typer.Option("--dims", help="UNet channel widths, comma separated.")] = "32,64,128",
    eval_every: Annotated[int, typer.Option("--eval-every", help="Steps between evaluations (0: none).")] = 1000,
    eval_episodes: Annotated[int, typer.Option("--eval-episodes", help="Held-out episodes per evaluation.")] = 5,
    final_episodes: Annotated[int, typer.Option("--final-episodes", help="Held-out episodes at the end.")] = 20,
    seed: Annotated[int, typer.Option("--seed", help="Training seed.")] = 0,
    dataset: Annotated[str, typer.Option("--dataset", help="Demonstrations npz (default: shipped).")] = "",
    out_path: Annotated[Path | None, typer.Option("--out", help="Checkpoint path (default: shipped place).")] = None,
    init: Annotated[str, typer.Option("--init", help="Continue from this checkpoint (same kind and widths).")] = "",
    init_encoders: Annotated[str, typer.Option("--init-encoders", help="Images: start the image encoders from this "
                                               "checkpoint of any kind (same cameras and encoder).")] = "",
    freeze_encoders: Annotated[bool, typer.Option("--freeze-encoders", help="Images: keep the --init-encoders "
                                                  "weights fixed.")] = False,
    crop: Annotated[int | None, typer.Option("--crop", help="Images: random-crop side in training, centre crop at "
                                             "run time (default 84 of 96 px, 76 of 84, 112 of 128).")] = None,
    encoder_widths: Annotated[str | None, typer.Option("--encoder-widths", help="Images: ResNet stage widths "
                                                       "(default 32,64,128; ResNet-18: 64,128,256,512).")] = None,
    encoder_blocks: Annotated[str | None, typer.Option("--encoder-blocks", help="Images: residual blocks per "
                                                       "stage (default 1,1,1; ResNet-18: 2,2,2,2).")] = None,
    keypoints: Annotated[int | None, typer.Option("--keypoints", help="Images: spatial-softmax keypoints "
                                                  "(default 32).")] = None,
    frame_every: Annotated[int, typer.Option("--frame-every", help="Images: render and train on each episode's "
                                             "every K-th step only (suites observing one step).")] = 1,
    also_frames: Annotated[list[str] | None, typer.Option("--also-frames", help="Images: another suite's rendering "
                                                          "of the same rows (e.g. libero_spatial_rendered, a "
                                                          "distractor sphere drawn in), mixed in at random; "
                                                          "repeatable.")] = None,
    device: DeviceOption = "cpu",
) -> None:
    """Train a policy of any kind on the expert demonstrations (EMA weights + card)."""
    from inspo_bench.training.train import TrainConfig
    from inspo_bench.training.train import train as run_training

    encoder = {"crop": crop, "keypoints": keypoints, "widths": _integers("--encoder-widths", encoder_widths),
               "blocks": _integers("--encoder-blocks", encoder_blocks)}
    cfg = TrainConfig(task=task, obs=obs, kind=policy, dataset=dataset, minutes=minutes, max_steps=steps,
                      batch=batch, options=_kind_options(group, grouping, positives, option or []), lr=lr,
                      down_dims=_integers("--dims", dims) or (), encoder={k: v for k, v in encoder.items() if v},
                      eval_every=eval_every, eval_episodes=eval_episodes, final_eval_episodes=final_episodes,
                      seed=seed, init=init, init_encoders=init_encoders,
                      freeze_encoders=freeze_encoders, frame_every=frame_every,
                      also_frames=tuple(also_frames or ()), device=device,
                      command="inspo-bench " + " ".join(cli_app.ARGV))
    progress = progress_bar()
    bar = progress.add_task(f"train {policy}", total=steps if steps < 1_000_000 else None, info="")
    last_eval = {"score": float("nan")}

    def on_log(rec: dict[str, Any]) -> None:
        if rec["step"] == 1:
            progress.start()  # only once the data, the options and the device have been checked
        last_eval["score"] = rec.get("eval_score", last_eval["score"])
        info = f"loss {rec['loss']:.4f}  {rec['samples_per_s']:.0f} obs/s  eval {last_eval['score']:.1f}"
        progress.update(bar, completed=rec["step"], info=info)
        if "eval_score" in rec and not err.is_terminal:
            err.print(f"step {rec['step']} {rec['seconds']:.0f}s {info}", highlight=False)

    try:
        card = run_training(cfg, out_path, on_log)
    finally:
        progress.stop()
    held = card["heldout_score"]
    score = "no held-out evaluation" if held["mean_task_score"] is None else \
        f"held-out score {held['mean_task_score']:.1f} over {held['episodes']} episodes"
    out.print(f"{card['checkpoint']}: {card['steps']} steps, {card['seconds']:.0f} s, {card['parameters']} params, "
              f"{score}")




def _integers(flag: str, text: str | None) -> tuple[int, ...] | None:
    if text is None:
        return None
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"{flag} wants comma-separated integers, got '{text}'") from None


@app.command("render-demos")
def render_demos(
    suite: Annotated[str, typer.Option("--suite", help="An image suite, e.g. pusht_image.")],
    dataset: Annotated[str, typer.Option("--dataset", help="Demonstrations npz (default: the task's shipped one).")]
    = "",
    workers: Annotated[int, typer.Option("--workers", help="Rendering processes.")] = 2,
    frame_every: Annotated[int, typer.Option("--frame-every", help="Each episode's every K-th step only (as "
                                             "train --frame-every K reads them).")] = 1,
) -> None:
    """Render the demonstrations' stored states as the suite observes them, into the frame cache."""
    from inspo_bench.core.spec import load_suite
    from inspo_bench.training.frames import check_renderable
    from inspo_bench.training.frames import render_demos as render
    from inspo_bench.training.train import dataset_path

    if workers < 1:
        raise UserError("--workers must be at least 1")
    spec = load_suite(suite)
    check_renderable(spec)
    path = dataset_path(spec.task, dataset)
    if not path.is_file():
        raise UserError(f"dataset {path} does not exist")
    with progress_bar() as progress:
        bar = progress.add_task(f"render {spec.name}", total=None, info="")
        meta = render(spec, path, workers, lambda done, total: progress.update(bar, completed=done, total=total),
                      every=frame_every)
    out.print(f"{meta['frames']} frames of {meta['features']} in {meta['seconds']:.0f} s ({meta['frames_per_s']:.0f} "
              f"frames/s, {workers} workers), {meta['bytes'] / 1e6:.0f} MB")


def _kind_options(group: int | None, grouping: str | None, positives: int | None,
                  items: list[str]) -> dict[str, Any]:
    """The kind's TrainOptions given on the command line (the kind itself validates them)."""
    from inspo_bench.cli.run import parse_params

    named = {"group": group, "grouping": grouping, "positives": positives}
    return {**{k: v for k, v in named.items() if v is not None}, **parse_params(items)}


@app.command()
def check(
    suite: Annotated[str, typer.Option("--suite", help="Suite name or path to a suite TOML file.")],
    policy: Annotated[str | None, typer.Option("--policy", help="Also check this policy (name or module:factory).")]
    = None,
    nfe: Annotated[int | None, typer.Option("--nfe", help="Sampler steps for a multi-step policy.")] = None,
) -> None:
    """Conformance: the suite's task (features, reset determinism, rollout vs simulator) and a policy."""
    from inspo_bench.analysis.conformance import ConformanceError, check_policy, check_task
    from inspo_bench.core.spec import load_suite
    from inspo_bench.engine.worker import make_policy
    from inspo_bench.store.scenestore import frozen_scenes

    spec = load_suite(suite)
    scene = frozen_scenes(spec, 1)[0][0]
    try:
        measured = check_task(spec, scene)
        out.print(f"task {spec.task}: ok (rollout within {measured['rollout_max_error']:.3g} of the simulator "
                  f"over {spec.horizons.predict} steps)")
        if policy is not None:
            check_policy(make_policy(policy, spec, nfe), spec, scene)
            out.print(f"policy {policy}: ok")
    except ConformanceError as exc:
        raise UserError(f"conformance: {exc}") from None
