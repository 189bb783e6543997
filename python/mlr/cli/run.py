"""`mlr collect`, `mlr evaluate` and `mlr demo`: the mission from the command line."""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path
from typing import List, Optional

import numpy as np

import mlr
from mlr.cli.args import CliError, floats, size
from mlr.collect import REJECTED, collect
from mlr import evaluate
from mlr.evaluate import (SeedIgnoredWarning, mean_interval, success_count, table)
from mlr.experts import SUGGESTED, load_expert, resolve_expert
from mlr.model import Model

FORKLIFT = "mlr/Forklift-v0"


def _make_env(env_id: str, task: Optional[str], size: Optional[tuple], **extra):
    import gymnasium

    import mlr.envs  # noqa: F401  (registers mlr/Forklift-v0)

    kwargs = dict(extra)
    if env_id == FORKLIFT:
        if task:
            kwargs["task"] = task
        if size:
            kwargs["height"], kwargs["width"] = size
    try:
        return gymnasium.make(env_id, **kwargs)
    except gymnasium.error.Error as e:
        raise CliError(f"cannot make environment {env_id!r}: {e}") from None


def _expert(spec: str):
    """The expert a --expert module:function names (mlr.experts' loader)."""
    try:
        return load_expert(spec)
    except ValueError as e:
        raise CliError(str(e)) from None


def _no_expert(env_id: str) -> str:
    return (f"{env_id} has no built-in expert: give --expert module:function "
            f"(for example {SUGGESTED.get(env_id, 'mlr.experts:cartpole for CartPole-v1')})")


def _returns_text(returns: List[float]) -> str:
    interval = mean_interval(returns)
    ci = f" (95% t-interval {interval[0]:.1f} to {interval[1]:.1f})" if interval else ""
    return f"{float(np.mean(returns)):.1f}{ci}"


def kept_text(summaries: List[dict], root) -> str:
    """How many episodes the memory kept and how many failed ones were set aside."""
    kept = [s for s in summaries if s["kept"]]
    rejected = len(summaries) - len(kept)
    if rejected == 0:
        return f"kept all {len(kept)} episodes ({sum(s['samples'] for s in kept)} samples) in the memory"
    return (f"kept {len(kept)} successful episodes ({sum(s['samples'] for s in kept)} samples); discarded {rejected} "
            f"that failed (moved to {Path(root) / REJECTED}, which learning does not read; --keep-failed keeps them)")


def cmd_collect(args: argparse.Namespace) -> int:
    if args.env != FORKLIFT:
        for option, value in (("--task", args.task), ("--size", args.size), ("--noise", args.noise)):
            if value is not None:
                raise CliError(f"{option} is for the forklift ({FORKLIFT}), got --env {args.env}")
    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration: expected seconds > 0, got {args.duration:g}")
    if args.rate_hz is not None and not args.rate_hz > 0:
        raise CliError(f"--rate-hz: expected a rate > 0, got {args.rate_hz:g}")
    # the forklift's episodes last the duration (its time limit: a tour drives until then);
    # other environments' are cut after as many of their steps
    extra = {"time_limit": args.duration} if args.duration is not None and args.env == FORKLIFT else {}
    env = _make_env(args.env, args.task, args.size, **extra)
    max_steps = None
    if args.duration is not None and args.env != FORKLIFT:
        fps = float(env.metadata.get("render_fps") or 0)
        if fps <= 0:
            raise CliError(f"--duration needs the environment's control rate (metadata render_fps); {args.env} has none")
        max_steps = max(1, int(round(args.duration * fps)))
    if args.expert:
        if args.noise is not None:
            raise CliError("--noise is for the forklift's own expert, not for --expert")
        expert = _expert(args.expert)
    elif args.env == FORKLIFT:
        noise = args.noise if args.noise is not None else "demonstration"  # the task's
        expert = resolve_expert(env, None, "collect", noise=noise, seed=args.seed)
    else:
        raise CliError(_no_expert(args.env))
    seeds = list(range(args.seed, args.seed + args.episodes))
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SeedIgnoredWarning)  # said below, as a line of its own
        try:
            summaries = collect(env, expert, args.episodes, args.root, seeds=seeds, label=args.label,
                                max_steps=max_steps, rate_hz=args.rate_hz,
                                keep="all" if args.keep_failed else "successful", progress=not args.quiet)
        except ValueError as e:
            raise CliError(str(e)) from None
    for w in caught:
        if not issubclass(w.category, SeedIgnoredWarning):
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    steps = sum(s["samples"] for s in summaries)
    counted = success_count(summaries)
    success = (f"expert success {counted[0]}/{counted[1]}" if counted
               else "expert success not reported by the environment")
    print(f"recorded {len(summaries)} episodes ({steps} samples, {success}, return "
          f"{_returns_text([s['return'] for s in summaries])}) into {args.root} in {time.perf_counter() - t0:.1f} s")
    print(kept_text(summaries, args.root))
    for message in dict.fromkeys(str(w.message) for w in caught if issubclass(w.category, SeedIgnoredWarning)):
        print(f"warning: {message}", file=sys.stderr)
    print(f"next: mlr learn {args.root} -o model.mlr")
    return 0


def evaluate_model(model: Path, *, env_id: Optional[str], task: Optional[str], episodes: int, seed: int,
                   baselines: List[str], memory_root: Optional[Path], rule: Optional[str], k: int,
                   novelty_threshold: Optional[float], quiet: bool, size: Optional[tuple] = None,
                   expert: Optional[str] = None) -> dict:
    """`mlr evaluate`'s arguments resolved (the environment the model's card names, the
    camera it was learned on, the expert spec), then mlr.evaluate.evaluate_model."""
    loaded = Model.load(model)
    card = loaded.card
    env_id = env_id or card.get("env") or FORKLIFT
    if size is None and env_id == FORKLIFT:
        # the camera the model was learned on
        size = next((tuple(p.source_shape[:2]) for p in loaded.preprocess.parts if p.kind == "image"), None)
    env = _make_env(env_id, task or card.get("task"), size)
    expert_given = _expert(expert) if expert is not None else None  # a wrong spec stops before any run
    root = memory_root or (Path(card["memory"]) if card.get("memory") else None)
    memory = mlr.Memory.open(root) if root is not None and root.is_dir() else None
    policy_options = {"rule": rule, "k": k}
    if novelty_threshold is not None:
        policy_options["novelty_threshold"] = novelty_threshold
    try:
        run = evaluate.evaluate_model(loaded, env, list(range(seed, seed + episodes)), baselines=baselines,
                                      memory=memory, expert=expert_given, expert_name=expert,
                                      policy_options=policy_options, progress=not quiet)
    except evaluate.BaselineError as e:
        raise CliError(f"{e}" + (": --memory ROOT" if "demonstrations" in str(e) else "")) from None
    run["setup"].update({"model": str(model), "env": env_id, "task": task or card.get("task")})
    return run


def cmd_evaluate(args: argparse.Namespace) -> int:
    from mlr.report import write_report

    model = Path(args.model)
    if not model.is_file():
        raise CliError(f"{model}: no such model file")
    baselines = [] if args.baselines in ("", "none") else args.baselines.split(",")
    if args.expert and "expert" not in baselines:
        raise CliError(f"--expert is for the expert baseline, which --baselines {args.baselines!r} leaves out")
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SeedIgnoredWarning)  # said below, once
        run = evaluate_model(model, env_id=args.env, task=args.task, episodes=args.episodes, seed=args.seed,
                             baselines=baselines, memory_root=Path(args.memory) if args.memory else None,
                             rule=args.rule, k=args.k, novelty_threshold=args.novelty_threshold, quiet=args.quiet,
                             expert=args.expert)
    for line in run["notes"] + [f"warning: {w}" for w in run["warnings"]]:
        print(line, file=sys.stderr)
    print(table(run["results"]))
    out = Path(args.out) if args.out else model.parent / "evaluation"
    paths = write_report(out, run["results"], title=f"Evaluation of {model.name}", setup=run["setup"],
                         env=run["env"], demonstrations=run["demonstrations"])
    print(f"\nwrote {paths['json']} and {paths['markdown']} in {time.perf_counter() - t0:.1f} s")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """collect -> learn -> evaluate, with everything under one run folder."""
    from mlr.cli.learn import describe
    from mlr.report import write_report

    run_dir = Path(args.dir)
    memory = run_dir / "memory"
    if memory.exists() and any(memory.iterdir()):
        raise CliError(f"{memory} holds recordings already: give another --dir or remove it")
    t0 = time.perf_counter()
    h, w = args.size
    print(f"== 1. collect: {args.episodes} expert episodes of the {args.task} task (seeds 0..{args.episodes - 1}, "
          f"camera {w} x {h}, action noise {args.noise})")
    env = _make_env(FORKLIFT, args.task, args.size)
    from mlr.envs import ForkliftExpert

    summaries = collect(env, ForkliftExpert(noise=args.noise, seed=0), args.episodes, memory,
                        seeds=range(args.episodes), progress=not args.quiet)
    print(f"   {sum(s['samples'] for s in summaries)} samples, expert success "
          f"{sum(s['success'] is True for s in summaries)}/{len(summaries)}; {kept_text(summaries, memory)}")
    print(f"== 2. learn: gray {args.resize[0]} x {args.resize[1]}, {args.n_components} components")
    model = run_dir / "model.mlr"
    t1 = time.perf_counter()
    learned = Model.learn(memory, resize=tuple(args.resize), n_components=args.n_components, progress=not args.quiet)
    learned.save(model)
    print(f"learned from {len(learned)} samples in {time.perf_counter() - t1:.2f} s")
    print(describe(learned.eigenspace))
    print(f"wrote {model} ({model.stat().st_size / 1e6:.2f} MB)")
    seed = 1000
    print(f"== 3. evaluate on {args.eval_episodes} held-out seeds ({seed}..{seed + args.eval_episodes - 1})")
    run = evaluate_model(model, env_id=FORKLIFT, task=args.task, episodes=args.eval_episodes, seed=seed,
                         baselines=["expert", "replay", "raw-nn"], memory_root=memory, rule=None, k=1,
                         novelty_threshold=None, quiet=args.quiet, size=args.size)
    print()
    print(table(run["results"]))
    write_report(run_dir / "evaluation", run["results"], title="mlr demo", setup=run["setup"], env=run["env"],
                 demonstrations=run["demonstrations"])
    print(f"\nfiles under {run_dir}: memory/, model.mlr, evaluation/report.md "
          f"({time.perf_counter() - t0:.0f} s in all)")
    return 0


def add_run_parsers(sub) -> None:
    c = sub.add_parser("collect", help="record expert demonstrations from a gymnasium environment into a memory")
    c.add_argument("--env", default=FORKLIFT,
                   help=f"a gymnasium id, or module:id to import its module first (default {FORKLIFT})")
    c.add_argument("--expert", metavar="MODULE:FUNCTION",
                   help="the expert: a function of (env), (env, observation) or (observation), or a class to "
                        "make with no arguments, e.g. mlr.experts:cartpole (default: the forklift's own)")
    c.add_argument("--task", choices=["route", "pallet", "tour"],
                   help="the forklift's task (default route; tour: laps of the hall until --duration)")
    c.add_argument("--duration", type=float, metavar="S",
                   help="seconds each episode lasts at most (the forklift's time limit, default 120)")
    c.add_argument("--rate-hz", type=float, metavar="R",
                   help="record at R Hz while the environment steps at its own rate (the forklift: 10 Hz; "
                        "the paper recorded at 1 Hz); default every step")
    c.add_argument("--size", type=size, metavar="HxW", help="the forklift camera (default 120x160)")
    c.add_argument("--episodes", type=int, default=10)
    c.add_argument("--seed", type=int, default=0, help="the first episode's seed (then +1 each)")
    c.add_argument("--root", default="memory", help="the memory root to record into (default ./memory)")
    c.add_argument("--label", default="demo", help="recordings are LABEL-<seed> (default demo)")
    c.add_argument("--noise", type=floats,
                   help="the forklift expert's action noise, std of velocity, angular velocity, fork "
                        "(default 0.1,0.3,0 on the route, 0.05,0.15,0 for the pallet)")
    c.add_argument("--keep-failed", action="store_true",
                   help="keep episodes that did not succeed in the memory (default: move them to ROOT/.rejected/; "
                        "environments that never report success keep every episode)")
    c.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    c.set_defaults(run=cmd_collect)

    e = sub.add_parser("evaluate", help="closed-loop runs of a model on held-out seeds, with baselines and a report")
    e.add_argument("--env", help=f"a gymnasium id, or module:id (default: the model's, else {FORKLIFT})")
    e.add_argument("--expert", metavar="MODULE:FUNCTION",
                   help="the expert baseline, as for mlr collect (default: the forklift's own; other "
                        "environments: none)")
    e.add_argument("--model", required=True, help="the model file (mlr learn ROOT writes it)")
    e.add_argument("--task", choices=["route", "pallet", "tour"], help="default: the task the memory was recorded on")
    e.add_argument("--episodes", type=int, default=20)
    e.add_argument("--seed", type=int, default=1000, help="the first held-out seed (default 1000)")
    e.add_argument("--baselines", default="expert,replay,raw-nn",
                   help="comma-separated: expert, replay, raw-nn; or none (default all three)")
    e.add_argument("--memory", help="the demonstrations, for the baselines (default: the model's memory)")
    e.add_argument("--rule", help="consensus rule (default: the index's)")
    e.add_argument("-k", type=int, default=1, help="neighbours whose actions are averaged (default 1)")
    e.add_argument("--novelty-threshold", type=float, help="the gate (default: the index's; inf: off)")
    e.add_argument("-o", "--out", help="report folder (default: evaluation/ beside the model)")
    e.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    e.set_defaults(run=cmd_evaluate)

    d = sub.add_parser("demo", help="collect, learn and evaluate the forklift in one go")
    d.add_argument("--dir", default="mlr-demo", help="the run folder (default ./mlr-demo)")
    d.add_argument("--task", choices=["route", "pallet"], default="route")
    d.add_argument("--episodes", type=int, default=10, help="expert demonstrations (default 10)")
    d.add_argument("--eval-episodes", type=int, default=20, help="held-out evaluation episodes (default 20)")
    d.add_argument("--size", type=size, default=(120, 160), metavar="HxW", help="camera (default 120x160)")
    d.add_argument("--resize", type=size, default=(30, 40), metavar="HxW", help="learned image size (default 30x40)")
    d.add_argument("-n", "--n-components", type=int, default=20)
    d.add_argument("--noise", type=floats, default=[0.1, 0.3, 0.0])
    d.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    d.set_defaults(run=cmd_demo)
