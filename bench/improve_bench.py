#!/usr/bin/env python3
"""What corrections buy: success per round of `mlr improve` (DAgger, intervention) beside
a demonstrations-only model given the same number of expert samples, on held-out seeds.

For each demonstration set (--repeats of them, seeds 0.., 100.., ...), it records --demos
expert episodes with mlr.collect (failed ones set aside, as `mlr collect` does), learns
the first model with `mlr learn`'s defaults, and evaluates it, the expert itself and each
round's model on the held-out seeds 1000.. (--eval episodes) with mlr.evaluate's closed
loop. Each mode runs mlr.improve on its own copy of the memory (--rounds rounds of
--episodes correction episodes, seeds 2000..). The baseline: for each round's number of
expert labels (the samples in its memory), a model learned the same way from more expert
demonstrations (seeds 500.. of the set, whole episodes until at least that many samples).
Expert labels are what the memory holds; expert queries add the states the expert was
asked about only to check the model (intervention) and are reported beside them.

    pip install metaworld                       # Meta-World 3.x (Farama), its scripted policies
    python bench/improve_bench.py               # mlr/MetaWorld-push-v3: about 10 minutes on 2 cores
    python bench/improve_bench.py --env CartPole-v1 --expert mlr.experts:cartpole
    python bench/improve_bench.py --quick       # 3 demonstrations, 1 round, 5 episodes: about 30 s

Prints a markdown table to stdout (success: the median over the sets, and the 95% Wilson
interval of all their episodes together; the return's median), progress to stderr, and
writes every round of every set to --json (default bench/results/improve.json). Nothing
here is timed: the environments and the policies are deterministic for given seeds.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import statistics
import sys
import tempfile
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import Session, bench_parser, comma_separated, log, machine_info, positive_int, set_log_name

MODES = ("dagger", "intervention")


def evaluate(env, model, seeds: list, name: str) -> dict:
    """Closed-loop success and return of a model (mlr.evaluate.run_episodes)."""
    from gymnasium import spaces

    import mlr
    from mlr.evaluate import run_episodes

    discrete = isinstance(env.action_space, spaces.Discrete)
    result = run_episodes(env, lambda env: mlr.MLRPolicy(model, discrete=discrete), seeds, name=name,
                          progress=False)
    return counts(result)


def counts(result: dict) -> dict:
    s = result["summary"]
    return {"successes": s["successes"], "episodes": s["episodes"], "success_rate": s["success_rate"],
            "return_mean": s["return_mean"]}


def demonstration_set(env, expert, root: Path, seeds: list) -> dict:
    import mlr

    summaries = mlr.collect(env, expert, len(seeds), root, seeds=seeds, progress=False)
    kept = [s for s in summaries if s["kept"]]
    return {"episodes": len(summaries), "kept": len(kept), "samples": sum(s["steps"] for s in kept),
            "kept_steps": [s["steps"] for s in kept], "recordings": [s["recording"] for s in kept]}


def subset_memory(pool: dict, target: int, root: Path) -> tuple:
    """A memory of the pool's first whole episodes holding at least target samples."""
    total, chosen = 0, []
    for steps, path in zip(pool["kept_steps"], pool["recordings"]):
        if total >= target:
            break
        chosen.append(path)
        total += steps
    if total < target:
        raise RuntimeError(f"improve_bench: the baseline pool holds {total} samples, {target} needed: "
                           "give a larger --pool")
    root.mkdir(parents=True)
    for path in chosen:
        shutil.copytree(path, root / Path(path).name)
    return root, total, len(chosen)


def learn_options(text: str | None) -> dict:
    """--learn's JSON as Model.learn options: inputs given as objects become mlr.View."""
    import mlr

    if not text:
        return {}
    options = json.loads(text)
    if not isinstance(options, dict):
        raise SystemExit(f"improve_bench: --learn expects a JSON object of Model.learn options, got {text!r}")
    if isinstance(options.get("inputs"), list):
        options["inputs"] = [mlr.View(**v) if isinstance(v, dict) else v for v in options["inputs"]]
    for key in ("resize", "crop"):
        if isinstance(options.get(key), list):
            options[key] = tuple(options[key])
    return options


def json_ready(value):
    """Learn options as JSON values (a View as its fields)."""
    import dataclasses

    if dataclasses.is_dataclass(value):
        return json_ready(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value


def run_set(args, k: int, work: Path, expert_row: dict | None) -> dict:
    import gymnasium

    import mlr
    import mlr.envs  # noqa: F401  (registers mlr/Forklift-v0)
    from mlr.experts import load_expert
    from mlr.improve import improve, learn_options_of

    env = gymnasium.make(args.env, **args.env_kwargs)
    expert = load_expert(args.expert)
    eval_seeds = list(range(1000, 1000 + args.eval))
    demos = demonstration_set(env, expert, work / "demos", list(range(100 * k, 100 * k + args.demos)))
    log(f"set {k}: {demos['kept']}/{demos['episodes']} demonstrations kept, {demos['samples']} samples")
    model = mlr.Model.learn(work / "demos", **learn_options(args.learn))
    options = learn_options_of(model)
    out = {"set": k, "demonstrations": demos, "learn_options": json_ready(options), "modes": {}}
    for mode in args.modes:
        root = work / mode
        shutil.copytree(work / "demos", root)
        rows = improve(env, expert, model, root=root, rounds=args.rounds, episodes=args.episodes, mode=mode,
                       seeds=range(2000 + 100 * k, 2000 + 100 * k + args.rounds * args.episodes),
                       eval_seeds=eval_seeds, tolerance=args.tolerance if mode == "intervention" else None,
                       takeover_steps=args.takeover_steps, beta=args.beta if mode == "dagger" else 0.0,
                       progress=False,
                       on_round=lambda row, mode=mode: log(
                           f"set {k} {mode} round {row['round']}: {row['successes']}/{row['episodes']} "
                           f"({row['samples']} samples, {row['expert_queries']} queries)"))
        out["modes"][mode] = rows
    # the baseline: as many expert samples, all from demonstrations
    targets = sorted({row["expert_labels"] for rows in out["modes"].values() for row in rows[1:]})
    pool_seeds = list(range(10000 + 1000 * k, 10000 + 1000 * k + args.pool))
    pool = demonstration_set(env, expert, work / "pool", pool_seeds) if targets else None
    baseline = {}
    for target in targets:
        if pool is not None:
            # the set's own demonstrations first, then the pool's
            merged = {"kept_steps": demos["kept_steps"] + pool["kept_steps"],
                      "recordings": demos["recordings"] + pool["recordings"]}
            root, samples, episodes = subset_memory(merged, target, work / f"baseline-{target}")
            learned = mlr.Model.learn(root, **options)
            row = evaluate(env, learned, eval_seeds, f"demonstrations only, {samples}")
            baseline[target] = dict(row, samples=samples, demonstrations=episodes)
            log(f"set {k} demonstrations only, {samples} samples ({episodes} episodes): "
                f"{row['successes']}/{row['episodes']}")
    out["baseline"] = [baseline[t] | {"target": t} for t in targets]
    if expert_row is None:
        from mlr.evaluate import expert_policy, run_episodes

        out["expert"] = counts(run_episodes(env, expert_policy(expert), eval_seeds, name="expert", progress=False))
        log(f"expert: {out['expert']['successes']}/{out['expert']['episodes']}")
    env.close()
    return out


def wilson(successes: int, episodes: int) -> str:
    from mlr.evaluate import wilson_interval

    if not episodes:
        return "—"
    low, high = wilson_interval(successes, episodes)
    return f"{100 * low:.0f}–{100 * high:.0f}%"


def row_text(name: str, labels: list, queries: list, results: list) -> str:
    rates = [r["success_rate"] for r in results if r.get("success_rate") is not None]
    if rates:
        k, n = sum(r["successes"] for r in results), sum(r["episodes"] for r in results)
        success = f"{100 * statistics.median(rates):.0f}% ({k}/{n})"
        interval = wilson(k, n)
    else:
        success, interval = "not reported", "—"
    ret = statistics.median(r["return_mean"] for r in results)
    labels_text = f"{statistics.median(labels):.0f}" if labels else "—"
    queries_text = f"{statistics.median(queries):.0f}" if queries else "—"
    return f"| {name} | {labels_text} | {queries_text} | {success} | {interval} | {ret:.1f} |"


def table(sets: list, modes: list) -> str:
    lines = ["| policy | expert labels | expert queries | success, median | 95% CI (all episodes) | return, median |",
             "|---|---:|---:|---:|---|---:|"]
    expert = sets[0]["expert"]
    lines.append(row_text("expert (scripted)", [], [], [expert]))
    rounds = len(sets[0]["modes"][modes[0]]) if modes else 0
    for mode in modes:
        for r in range(rounds):
            rows = [s["modes"][mode][r] for s in sets]
            name = "demonstrations only (round 0)" if r == 0 else f"{mode}, round {r}"
            if r == 0 and mode != modes[0]:
                continue
            lines.append(row_text(name, [x["expert_labels"] for x in rows], [x["expert_queries"] for x in rows],
                                  rows))
            if r > 0:
                matched = [next(b for b in s["baseline"] if b["target"] == s["modes"][mode][r]["expert_labels"])
                           for s in sets]
                lines.append(row_text(f"demonstrations only, as many labels as {mode} round {r}",
                                      [b["samples"] for b in matched], [b["samples"] for b in matched], matched))
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = bench_parser(__doc__, "improve.json", "3 demonstrations, 1 round of 2 episodes, 5 held-out episodes",
                          repeats_default=1, repeats_help="demonstration sets, each with its own seeds (default 1)")
    parser.add_argument("--env", default="mlr/MetaWorld-push-v3", help="a gymnasium id (default mlr/MetaWorld-push-v3)")
    parser.add_argument("--env-kwargs", type=json.loads, default={},
                        help='the environment\'s keyword arguments as JSON, e.g. \'{"task": "pallet"}\'')
    parser.add_argument("--expert", default="mlr.experts:metaworld", help="module:function (default mlr.experts:metaworld)")
    parser.add_argument("--learn", default=None,
                        help="Model.learn options for the first model as JSON (inputs may be mlr.View fields: "
                             '[{"channel": "camera", "weight": 1, "color": "red_excess", "crop": [70, 40, 50, 80]}]); '
                             "default: mlr learn's defaults")
    parser.add_argument("--demos", type=positive_int, default=20, help="expert demonstrations (default 20)")
    parser.add_argument("--rounds", type=positive_int, default=3, help="rounds of corrections (default 3)")
    parser.add_argument("--episodes", type=positive_int, default=10, help="correction episodes a round (default 10)")
    parser.add_argument("--eval", type=positive_int, default=50, help="held-out episodes, seeds 1000.. (default 50)")
    parser.add_argument("--modes", type=comma_separated(MODES), default=list(MODES),
                        help="dagger, intervention or both (default both)")
    parser.add_argument("--tolerance", type=float, default=0.5,
                        help="intervention: take over where an action component differs by more (default 0.5)")
    parser.add_argument("--takeover-steps", type=positive_int, default=10, help="intervention (default 10)")
    parser.add_argument("--beta", type=float, default=0.0, help="DAgger's beta in round 1 (default 0)")
    parser.add_argument("--pool", type=positive_int, default=300,
                        help="extra demonstrations recorded for the sample-matched baseline, seeds 10000.. "
                             "(default 300)")
    args = parser.parse_args(argv)
    if args.quick:
        args.demos, args.rounds, args.episodes, args.eval, args.pool = 3, 1, 2, 5, 40
    set_log_name("improve_bench")
    if args.env.startswith("mlr/MetaWorld-"):
        try:
            import metaworld  # noqa: F401
        except ImportError:
            log("Meta-World is not installed: pip install metaworld (or give --env CartPole-v1 "
                "--expert mlr.experts:cartpole)")
            return 1
    import mlr

    session = Session()
    sets = []
    with contextlib.ExitStack() as stack, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Meta-World's own deprecation notes
        work = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="mlr-improve-")))
        for k in range(args.repeats):
            sets.append(run_set(args, k, work / f"set-{k}", sets[0]["expert"] if sets else None))
            if k:
                sets[-1]["expert"] = sets[0]["expert"]
    text = table(sets, args.modes)
    print(f"{args.env}, {args.demos} demonstrations, {args.rounds} rounds of {args.episodes} correction episodes, "
          f"{args.eval} held-out episodes (seeds 1000..{999 + args.eval}), {args.repeats} set(s)\n")
    print(text)
    report = {"env": args.env, "env_kwargs": args.env_kwargs, "learn": args.learn, "expert": args.expert,
              "demos": args.demos, "rounds": args.rounds,
              "episodes": args.episodes, "eval": args.eval, "tolerance": args.tolerance,
              "takeover_steps": args.takeover_steps, "beta": args.beta, "sets": sets, "table": text,
              "machine": machine_info(mlr.cpu_info())}
    session.write_report(args.json, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
