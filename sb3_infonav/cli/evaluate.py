"""``sb3-infonav evaluate``: a model (or a reference policy) on a task list, in the shape of the paper's Table I.

Writes under ``--out``:

- ``metrics.json``: the table as JSON (schema below),
- ``tasks.json``: the task list evaluated (pass it back with ``--tasks`` to rerun the same episodes),
- ``distance.png``: SR and SPL against the start's geodesic distance (Fig. 3),
- ``trajectories.png`` and ``maps/*.png``: top-down maps of the farthest successes and failures (Fig. 5),
- ``videos/episode_*.mp4`` (``.gif`` when no mp4 codec opens): views, target and map of ``--video K`` episodes.

``metrics.json``::

    {"schema": "sb3-infonav/evaluation/v1",
     "label": <model file name without .zip> | "oracle" | "random",
     "config": {"env_id", "split", "targets", "policy", "model", "algo", "deterministic", "stop_threshold",
                "move_temperature", "latent_mean", "seed", "n_envs", "n_tasks", "tasks_file", "env_kwargs", "bin_width"},
     "summary": {"n_episodes", "sr", "spl", "n_long", "sr_long", "spl_long", "p", "cr",
                 "mean_path_length", "mean_shortest_path_length", "mean_collisions",
                 "mean_geodesic_distance", "mean_distance_to_goal", "mean_return",
                 "end_success", "end_wrong_stop", "end_wrong_stop_near", "end_step_limit", "mean_wrong_stop_step",
                 "n_goal_visible_at_start", "sr_goal_visible_at_start", "sr_goal_not_visible_at_start"},
     "per_category": {category: <summary>},
     "per_distance": [{"lo", "hi", "n", "sr", "spl"}],
     "episodes": [{"index", "task", "scene_category", "shortest_path_length", "geodesic_distance",
                   "euclidean_distance", "geodesic_ratio", "success", "spl", "path_length",
                   "collisions", "distance_to_goal", "episode_return", "actions"}],
     "baselines": {label: {"summary", "per_category", "per_distance"}},   (with --baselines)
     "files": {"tasks", "distance_plot", "trajectories", "maps", "videos"}}

Rates are fractions in [0, 1] (the printed table shows %); ``sr_long``/``spl_long`` are the L >= 5
columns; a rate over an empty set is ``null``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from sb3_infonav.evaluation import ALGOS, SCHEMA
from sb3_infonav.validation import check_move_temperature, check_stop_threshold

DEFAULT_ENV = "InfoNav/SynthHouse-v0"
DEFAULT_EPISODES = 100


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``evaluate`` subcommand.

    :param subparsers: the ``sb3-infonav`` subparsers
    """
    p = subparsers.add_parser(
        "evaluate",
        help="evaluate a model or a reference policy: Table I, Fig. 3, trajectory maps, videos",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("model", nargs="?", help="the saved model (.zip); not needed with --policy oracle|random")
    p.add_argument("--env", default=DEFAULT_ENV, help=f"env id (default {DEFAULT_ENV})")
    p.add_argument(
        "--split",
        default="test",
        help="scene split: train | val | test (default test), or all: every scene, as the authors' AI2-THOR lists "
        "span val and test scenes",
    )
    p.add_argument("--targets", default="known", choices=("known", "novel", "all"), help="goal classes (default known)")
    p.add_argument(
        "--episodes",
        type=int,
        default=None,
        help=f"episodes: the first N tasks of --tasks (or of the env's own task list), else N sampled tasks "
        f"(default: all / {DEFAULT_EPISODES})",
    )
    p.add_argument("--tasks", default=None, help='task list JSON to replay (a list of tasks or {"tasks": [...]})')
    p.add_argument("--out", default=None, help="output directory (default: <model>-eval/ or eval-<policy>/)")
    p.add_argument("--video", type=int, default=0, metavar="K", help="write videos of the first K episodes")
    p.add_argument("--maps", type=int, default=3, metavar="N", help="trajectory maps of N successes and N failures")
    p.add_argument("--n-envs", type=int, default=1, help="env processes (SubprocVecEnv when > 1)")
    p.add_argument(
        "--policy",
        default=None,
        choices=("model", "oracle", "random"),
        help="model (default when MODEL is given), or a reference policy without a model",
    )
    p.add_argument("--baselines", action="store_true", help="also evaluate the oracle and random rows on the same tasks")
    p.add_argument("--deterministic", action="store_true", help="take the most likely action instead of sampling")
    p.add_argument(
        "--stop-threshold",
        type=float,
        default=0.0,
        metavar="TAU",
        help="sample stop only where the policy gives it probability >= TAU (default 0: the policy as it is, as the "
        "paper samples); a decoding rule to choose on --split val",
    )
    p.add_argument(
        "--move-temperature",
        type=float,
        default=1.0,
        metavar="T",
        help="sample the movement actions at temperature T (their probabilities raised to 1/T, stop's kept; default "
        "1: as the policy gives them); above 1 fewer episodes run to the step limit. A decoding rule to choose on --split val",
    )
    p.add_argument(
        "--latent-mean",
        action="store_true",
        help="act on the posterior mean of z and sample only the actions (an InfoNavPolicy; the paper samples both); "
        "a decoding rule to choose on --split val",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of task sampling, of the random policy and of torch")
    p.add_argument("--device", default="auto", help="torch device of the model (default auto)")
    p.add_argument("--algo", default="auto", choices=("auto", *ALGOS), help="SB3 class to load MODEL with (default auto)")
    p.add_argument("--resolution", type=int, default=None, help="image side (default: the model's, else the env's)")
    p.add_argument("--env-kwargs", default=None, help='extra env kwargs as a JSON object, e.g. \'{"data_dir": "..."}\'')
    p.add_argument("--bin-width", type=float, default=1.0, help="geodesic distance bin of Fig. 3, metres (default 1)")
    p.set_defaults(func=run)
    return p


def _fail(msg: str) -> SystemExit:
    return SystemExit(f"sb3-infonav evaluate: error: {msg}")


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100.0 * x:.1f}"


def print_table(results: list[Any], title: str) -> None:
    """Print results as Table I (rich): one row per policy, then one per scene category of the first.

    :param results: :class:`~sb3_infonav.evaluation.EvaluationResult` rows, the evaluated policy first
    :param title: the table title
    """
    from rich.console import Console
    from rich.table import Table

    from sb3_infonav.metrics import NEAR_MISS_DISTANCE

    table = Table()
    for col in ("Model", "Episodes", "SR", "SPL", "SR L≥5", "SPL L≥5", "P", "CR"):
        table.add_column(col, justify="left" if col == "Model" else "right")

    def row(label: str, s: dict[str, Any], style: str | None = None) -> None:
        table.add_row(
            label,
            str(s["n_episodes"]),
            _pct(s["sr"]),
            _pct(s["spl"]),
            _pct(s["sr_long"]),
            _pct(s["spl_long"]),
            _pct(s["p"]),
            _pct(s["cr"]),
            style=style,
        )

    for k, r in enumerate(results):
        row(r.label, r.summary, "bold" if k == 0 else None)
        cats = r.per_category
        if k == 0 and len(cats) > 1:
            for c, s in cats.items():
                row(f"  {c}", s, "dim")
    console = Console()
    # titles on their own line: a rich title wider than its table wraps
    console.print(f"[bold]{title}[/bold]")
    console.print(table)
    console.print(f"{results[0].label}: SR / SPL (%) by start geodesic distance (Fig. 3)")
    bins = Table()
    bins.add_column("Geodesic (m)")
    bins.add_column("Episodes", justify="right")
    bins.add_column("SR", justify="right")
    bins.add_column("SPL", justify="right")
    for b in results[0].per_distance:
        bins.add_row(f"[{b['lo']:g}, {b['hi']:g})", str(b["n"]), _pct(b["sr"]), _pct(b["spl"]))
    console.print(bins)
    s = results[0].summary
    step = f" (at step {s['mean_wrong_stop_step']:.0f} on average)" if s.get("mean_wrong_stop_step") is not None else ""
    console.print(
        f"{results[0].label}: episodes end in success {_pct(s['end_success'])}%, a wrong stop {_pct(s['end_wrong_stop'])}%"
        f"{step}, the step limit {_pct(s['end_step_limit'])}%; {_pct(s['end_wrong_stop_near'])}% are wrong stops "
        f"within {NEAR_MISS_DISTANCE:g} m of the goal"
    )
    if s.get("n_goal_visible_at_start"):
        console.print(
            f"{results[0].label}: SR {_pct(s['sr_goal_visible_at_start'])}% when the goal is visible in a start view "
            f"({s['n_goal_visible_at_start']} episodes), {_pct(s['sr_goal_not_visible_at_start'])}% when it is not"
        )


def run(args: argparse.Namespace) -> int:
    """Run ``sb3-infonav evaluate`` with parsed arguments (see :func:`add_parser`)."""
    from sb3_infonav import evaluation as ev
    from sb3_infonav import viz
    from sb3_infonav.scenes.tasks import save_tasks

    policy_name = args.policy or ("model" if args.model else None)
    if policy_name is None:
        raise _fail("give a MODEL.zip to evaluate, or --policy oracle|random for a reference policy")
    if policy_name == "model" and not args.model:
        raise _fail("--policy model needs a MODEL.zip")
    if policy_name != "model" and args.model:
        raise _fail(f"--policy {policy_name} runs without a model; drop {args.model} or use --policy model")
    if args.n_envs < 1:
        raise _fail(f"--n-envs must be at least 1, got {args.n_envs}")
    if args.episodes is not None and args.episodes < 1:
        raise _fail(f"--episodes must be at least 1, got {args.episodes}")
    if args.video < 0 or args.maps < 0:
        raise _fail("--video and --maps must not be negative")
    try:
        check_stop_threshold(args.stop_threshold, "--stop-threshold")
    except ValueError as e:
        raise _fail(str(e)) from None
    try:
        check_move_temperature(args.move_temperature, "--move-temperature")
    except ValueError as e:
        raise _fail(str(e)) from None
    for flag, changed in (
        ("--stop-threshold", args.stop_threshold > 0.0),
        ("--move-temperature", args.move_temperature != 1.0),
        ("--latent-mean", args.latent_mean),
    ):
        if changed and (args.deterministic or policy_name != "model"):
            raise _fail(f"{flag} applies to a model's sampled actions; drop it with --deterministic or --policy oracle|random")
    try:
        extra = json.loads(args.env_kwargs) if args.env_kwargs else {}
    except json.JSONDecodeError as e:
        raise _fail(f"--env-kwargs is not valid JSON ({e}): {args.env_kwargs!r}") from None
    if not isinstance(extra, dict):
        raise _fail(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")

    model = None
    resolution = args.resolution
    if policy_name == "model":
        try:
            model = ev.load_model(args.model, args.algo, args.device)
        except (FileNotFoundError, ValueError, ImportError) as e:
            raise _fail(str(e)) from None
        if args.latent_mean:
            if not hasattr(model.policy, "latent_mean"):
                raise _fail(
                    f"--latent-mean needs a model with a latent z (InfoNavPolicy); {args.model} holds a "
                    f"{type(model.policy).__name__}"
                )
            try:
                model.policy.latent_mean = True
            except ValueError as e:
                raise _fail(f"--latent-mean: {e} ({args.model})") from None
        resolution = resolution or ev.model_resolution(model)
    split = None if args.split == "all" else args.split  # GraphNavEnv keeps every scene with split=None
    env_kwargs: dict[str, Any] = {**extra, "split": split, "targets": args.targets}
    if resolution is not None:
        env_kwargs["resolution"] = resolution
    if model is not None and "prev_collision" not in env_kwargs and ev.model_prev_collision(model):
        env_kwargs["prev_collision"] = True  # the model was trained to read collisions in prev_action
    try:
        ref = ev.make_env(args.env, env_kwargs)
        if model is not None:
            ev.check_spaces(model, ref)
        if args.tasks:
            tasks = ev.read_tasks(args.tasks, ref)
            tasks = tasks[: args.episodes] if args.episodes else tasks
        else:
            own = ref.task_list  # a dataset's published list, evaluated whole unless --episodes says otherwise
            tasks = ev.sample_tasks(ref, args.episodes or (len(own) if own else DEFAULT_EPISODES), args.seed)
    except (FileNotFoundError, ValueError, TypeError) as e:
        raise _fail(str(e)) from None

    if args.out:
        out = Path(args.out)
    elif args.model:
        m = Path(args.model)
        out = m.with_name(f"{m.name.removesuffix('.zip')}-eval")
    else:
        out = Path(f"eval-{policy_name}")
    out.mkdir(parents=True, exist_ok=True)
    # maps and videos of an earlier run into the same directory would read as part of this one
    for pattern in (
        "trajectories.png",
        "maps/success_*.png",
        "maps/failure_*.png",
        "videos/episode_*.mp4",
        "videos/episode_*.gif",
    ):
        for stale in out.glob(pattern):
            stale.unlink()

    config = {
        "env_id": args.env,
        "split": args.split,
        "targets": args.targets,
        "policy": policy_name,
        "model": str(args.model) if args.model else None,
        "algo": ev.resolve_algo(args.model, args.algo) if args.model else None,
        "deterministic": bool(args.deterministic),
        "stop_threshold": args.stop_threshold,
        "move_temperature": args.move_temperature,
        "latent_mean": bool(args.latent_mean),
        "seed": args.seed,
        "n_envs": args.n_envs,
        "n_tasks": len(tasks),
        "tasks_file": str(args.tasks) if args.tasks else None,
        "env_kwargs": {k: v for k, v in env_kwargs.items() if isinstance(v, (str, int, float, bool, type(None)))},
        "bin_width": args.bin_width,
    }

    def make_policy(name: str) -> ev.EvalPolicy:
        if name == "oracle":
            return ev.OraclePolicy()
        if name == "random":
            return ev.RandomPolicy(args.seed)
        label = Path(args.model).name.removesuffix(".zip")
        return ev.ModelPolicy(
            model,
            deterministic=args.deterministic,
            label=label,
            seed=args.seed,
            stop_threshold=args.stop_threshold,
            move_temperature=args.move_temperature,
            latent_mean=args.latent_mean,
        )

    names = [policy_name] + ([n for n in ("oracle", "random") if n != policy_name] if args.baselines else [])
    results = []
    t0 = time.perf_counter()
    for name in names:
        results.append(
            ev.evaluate(
                args.env,
                tasks,
                make_policy(name),
                env_kwargs,
                n_envs=args.n_envs,
                seed=args.seed,
                config={**config, "policy": name},
                bin_width=args.bin_width,
            )
        )
    elapsed = time.perf_counter() - t0
    main = results[0]

    files: dict[str, Any] = {
        "tasks": str(save_tasks(tasks, out / "tasks.json", env_id=args.env, split=args.split, targets=args.targets))
    }
    curves = {r.label: r.per_distance for r in results}
    files["distance_plot"] = str(
        viz.plot_distance_curves(
            curves, out / "distance.png", title=f"{main.label} on {args.env} ({args.split}, {args.targets} targets)"
        )
    )
    examples = viz.pick_examples(main.episodes, args.maps, args.maps)
    files["maps"] = [
        str(viz.plot_trajectory_map(ref, e, out / "maps" / f"{'success' if e.success else 'failure'}_{e.index:04d}.png"))
        for e in examples
    ]
    files["trajectories"] = str(viz.plot_trajectory_grid(ref, examples, out / "trajectories.png")) if examples else None
    files["videos"] = [
        str(viz.write_episode_video(ref, e, out / "videos" / f"episode_{e.index:04d}.mp4"))
        for e in main.episodes[: args.video]
    ]

    doc = {"schema": SCHEMA, **main.to_dict()}
    if len(results) > 1:
        doc["baselines"] = {r.label: r.to_dict(with_episodes=False) for r in results[1:]}
    doc["files"] = files
    (out / "metrics.json").write_text(json.dumps(doc, indent=1))

    p = main.summary["p"]
    print_table(results, f"{args.env} · {args.split} split · {args.targets} targets · {len(tasks)} tasks · P = {_pct(p)}%")
    print(
        f"evaluated {len(tasks)} tasks x {len(results)} polic{'y' if len(results) == 1 else 'ies'} in {elapsed:.1f} s; "
        f"wrote {out / 'metrics.json'}, {files['distance_plot']}"
        + (f", {files['trajectories']}" if files["trajectories"] else "")
        + (f", {len(files['videos'])} videos" if files["videos"] else "")
    )
    return 0
