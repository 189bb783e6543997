#!/usr/bin/env python3
"""Which defaults `mlr learn ROOT` should have for the forklift: the image size learned from
(--resize) and the number of components, chosen by closed-loop success, learn time and
step latency.

For each number of expert demonstrations of the route task (`mlr/Forklift-v0`, camera
160 x 120, the expert's default action noise, seeds 0..), every image size and every
component setting (fixed counts; 0.95 retained variance, today's default; and 0.95 with a
cap, emulated because n_components and retained_variance are exclusive: learn at 0.95,
read n, relearn with min(n, cap)), it learns as `mlr learn ROOT -o M -n N --resize HxW`
does (the same loader, mlr.learn and memory index), times the learning (median of
--repeats), and drives the forklift on held-out seeds 1000.. as `mlr evaluate --baselines
none` does: success, collisions, mean route distance, the policy's p50 step latency.
Then the pallet task at the two best settings, for the record: with the expert's default
noise (whose demonstrations all collide) and without noise.

    python bench/defaults_sweep.py            # 3 and 10 demonstrations: about 13 minutes on 2 cores
    python bench/defaults_sweep.py --demos 1,2 --no-pallet   # where the settings differ: about 5 minutes
    python bench/defaults_sweep.py --quick    # 3 demonstrations, 2 sizes, 3 episodes: about 30 s

Prints a markdown table to stdout, progress to stderr; writes every measurement to --json
(default bench/results/defaults_sweep.json, git-ignored) and the tables to the .md beside it.
Times are noisy on a shared machine: every time is a median, and each is also given as a
ratio to today's default (0.95 at the full camera) measured in the same invocation.
Success does not depend on timing: the simulation and the policy are deterministic.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/_common.py, however run
from _common import Session, bench_parser, log, machine_info, positive_int, set_log_name

set_log_name("defaults_sweep")

CAMERA = (120, 160)  # height x width, mlr collect's default
EVAL_SEED = 1000  # mlr evaluate's first held-out seed


# --------------------------------------------------------------------------------------------
# the settings


def image_size(text: str) -> tuple:
    """HxW, as `mlr learn --resize` takes it."""
    from mlr.cli.args import size

    return size(text)


def sizes_list(text: str) -> list:
    return [image_size(part) for part in text.split(",") if part.strip()]


def ints_list(text: str) -> list:
    return [positive_int(part) for part in text.split(",") if part.strip()]


def noises_list(text: str) -> list:
    """default, or a number (the std of velocity, angular velocity and fork alike)."""
    chosen = [part.strip() for part in text.split(",") if part.strip()]
    for part in chosen:
        if part != "default":
            float(part)  # argparse turns the ValueError into a usage error
    return chosen


def component_specs(counts: list, variance: float, cap: int) -> list:
    """The component settings: ("n", N), ("variance", V) and ("capped", V, CAP)."""
    return [("n", n) for n in counts] + [("variance", variance), ("capped", variance, cap)]


def spec_label(spec: tuple) -> str:
    if spec[0] == "n":
        return str(spec[1])
    if spec[0] == "variance":
        return f"{spec[1]:g} var"
    return f"{spec[1]:g} var, ≤ {spec[2]}"


def size_label(size: tuple) -> str:
    return f"{size[0]}x{size[1]}"


# --------------------------------------------------------------------------------------------
# collect, learn, evaluate: the library calls behind mlr collect, mlr learn and mlr evaluate


def collect_demos(root: Path, task: str, episodes: int, noise: list | None = None) -> dict:
    """mlr collect --task TASK --episodes N --root ROOT [--noise V,W,F] (seeds 0..; by
    default the expert's default action noise)."""
    from mlr.cli.run import FORKLIFT, FORKLIFT_NOISE, _make_env
    from mlr.collect import collect
    from mlr.envs import ForkliftExpert

    noise = FORKLIFT_NOISE if noise is None else noise
    env = _make_env(FORKLIFT, task, CAMERA)
    t0 = time.perf_counter()
    summaries = collect(
        env,
        ForkliftExpert(noise=noise, seed=0),
        episodes,
        root,
        seeds=range(episodes),
        progress=False,
    )
    env.close()
    return {
        "task": task,
        "episodes": episodes,
        "noise": list(noise),
        "samples": sum(s["steps"] for s in summaries),
        "expert_successes": sum(bool(s["success"]) for s in summaries),
        "seconds": time.perf_counter() - t0,
    }


def learn_args(root: Path, out: Path, size: tuple, n: int | None) -> argparse.Namespace:
    """The options `mlr learn ROOT -o OUT [-n N] [--resize HxW]` parses to, every other one
    at its default (rule, novelty threshold, outputs...): the index is the CLI's."""
    from mlr.cli import build_parser

    argv = ["learn", str(root), "-o", str(out), "-q"]
    argv += ["-n", str(n)] if n is not None else []
    argv += (
        ["--resize", size_label(size)] if size != CAMERA else []
    )  # full size: no --resize, as today
    return build_parser().parse_args(argv)


def timed_learn(
    X, pre, args: argparse.Namespace, repeats: int, retained_variance: float | None = None,
    max_components: int | None = None,
):
    """mlr.learn as mlr learn calls it, `repeats` times: the last eigenspace and the times."""
    import mlr

    times, e = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        e = mlr.learn(
            X,
            n_components=args.n_components,
            retained_variance=retained_variance,
            max_components=max_components,
            method=args.method,
            seed=args.seed,
            preprocess=pre,
        )
        times.append(time.perf_counter() - t0)
    return e, times


def write_model(memory, X, e, out: Path, args: argparse.Namespace) -> None:
    """The model (eigenspace, memory index of the recorded actions, card) in one file."""
    import mlr

    threshold = None if args.novelty_threshold < 0 else args.novelty_threshold
    index = mlr.Recognizer(e, inputs=X, outputs=memory.outputs("action"), provenance=memory.provenance,
                           rule=args.rule, novelty_threshold=threshold)
    mlr.Model.from_recognizer(index, {"env": "mlr/Forklift-v0"}).save(out)


def evaluate(model: Path, task: str, episodes: int) -> dict:
    """mlr evaluate --model MODEL --task TASK --episodes E --baselines none: the mlr row."""
    import warnings

    from mlr.cli.run import FORKLIFT, evaluate_model
    from mlr.evaluate import SeedIgnoredWarning

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SeedIgnoredWarning)
        run = evaluate_model(
            model,
            env_id=FORKLIFT,
            task=task,
            episodes=episodes,
            seed=EVAL_SEED,
            baselines=[],
            memory_root=None,
            rule=None,
            k=1,
            novelty_threshold=None,
            quiet=True,
        )
    run["env"].close()
    s = run["results"][0]["summary"]
    return {
        "successes": s["successes"],
        "episodes": s["episodes"],
        "success_ci95": s["success_ci95"],
        "collisions": s["collisions"],
        "mean_route_distance_m": s["mean_route_distance"],
        "step_ms_p50": s["latency_ms_p50"],
        "step_ms_p99": s["latency_ms_p99"],
        "gate_fire_rate": s["gate_fire_rate"],
        "mean_episode_time_s": s["mean_time"],
        "seconds": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------------------------
# one memory: every size and component setting


def sweep_memory(
    root: Path,
    work: Path,
    demos: int,
    task: str,
    sizes: list,
    specs: list,
    episodes: int,
    repeats: int,
    noise: str = "default",
) -> list:
    import mlr

    rows = []
    memory = mlr.Memory.open(root)
    camera = next(c for c in memory.recordings[0].schema.channels if c.kind == "image")
    for size in sizes:
        t0 = time.perf_counter()
        h, w, c = camera.shape
        pre = mlr.Preprocess.image(h, w, c, gray=True, height=size[0], width=size[1], channel=camera.name)
        X = memory.inputs(pre)
        read_s = time.perf_counter() - t0
        evaluated = {}  # components -> evaluation: the same n at the same size is the same model
        for spec in specs:
            label = f"{task}, {demos} demos ({noise} noise), {size_label(size)}, {spec_label(spec)}"
            out = work / f"{task}-{demos}-{noise}-{size_label(size)}-{spec[0]}-{spec[-1]}.mlr"
            probe_s = None
            if spec[0] == "n":
                args = learn_args(root, out, size, spec[1])
                e, times = timed_learn(X, pre, args, repeats)
            else:
                # the paper's rule: retained variance, capped by a count (whichever first)
                args = learn_args(root, out, size, None)
                cap = spec[2] if spec[0] == "capped" else None
                e, times = timed_learn(X, pre, args, repeats, retained_variance=spec[1], max_components=cap)
            n = e.n_components
            row = {
                "task": task,
                "demos": demos,
                "noise": noise,
                "samples": int(X.shape[0]),
                "size": list(size),
                "features": e.n_features,
                "setting": spec_label(spec),
                "spec": list(spec),
                "components": n,
                "retained_variance": float(e.explained_variance_ratio.sum()),
                "learn_s": statistics.median(times),
                "learn_s_runs": times,
                "probe_s": probe_s,
                "read_s": read_s,
            }
            if n in evaluated:
                setting, result = evaluated[n]
                row.update(result, same_model_as=setting)
                log(f"{label}: n = {n}, the same model as {setting}")
            else:
                write_model(memory, X, e, out, args)
                result = evaluate(out, task, episodes)
                row.update(result)
                evaluated[n] = (row["setting"], result)
                log(
                    f"{label}: n = {n} ({100 * row['retained_variance']:.1f}%), learn {row['learn_s']:.3f} s, "
                    f"success {result['successes']}/{result['episodes']}, step {result['step_ms_p50']:.3f} ms "
                    f"({result['seconds']:.0f} s)"
                )
                for path in (out, out.with_suffix(".idx")):
                    path.unlink(missing_ok=True)  # full-size models are tens of MB each
            rows.append(row)
    return rows


# --------------------------------------------------------------------------------------------
# choosing: success within noise of the best, then the cheapest


def fisher_worse_p(successes: int, best: int, n: int) -> float:
    """One-sided Fisher exact p that a setting with `successes`/n is worse than one with
    `best`/n (the hypergeometric tail P(X <= successes), X the first row's successes)."""
    total = successes + best
    denominator = math.comb(2 * n, n)
    return (
        sum(
            math.comb(total, k) * math.comb(2 * n - total, n - k)
            for k in range(max(0, total - n), successes + 1)
        )
        / denominator
    )


def step_cost(row: dict) -> int:
    """Multiply-adds of one step: projecting d features on n components and scanning the t
    stored projections. Deterministic, where the measured latency is noisy here."""
    return row["components"] * (row["features"] + row["samples"])


def recommend(rows: list, demo_counts: list) -> dict:
    """Among the route settings not worse than the best at any demo count (one-sided Fisher
    p >= 0.05), the one with the cheapest step at the most demonstrations."""
    settings = {}
    for r in rows:
        settings.setdefault((tuple(r["size"]), r["setting"]), {})[r["demos"]] = r
    best = {d: max(s[d]["successes"] for s in settings.values()) for d in demo_counts}
    within = []
    for key, by_demos in settings.items():
        p = min(
            fisher_worse_p(by_demos[d]["successes"], best[d], by_demos[d]["episodes"])
            for d in demo_counts
        )
        if p >= 0.05:
            within.append((step_cost(by_demos[max(demo_counts)]), key, p))
    within.sort(key=lambda item: (item[0], item[1][0][0] * item[1][0][1]))
    # with 20 episodes a 19/20 is within noise of 20/20, so the cheapest setting within
    # noise may sit next to a cliff; the cheapest of those with the most successes is the
    # one with margin (the step costs of small settings differ less than the timing noise)
    most = max(sum(v[d]["successes"] for d in demo_counts) for v in settings.values())
    top = sorted(
        (step_cost(v[max(demo_counts)]), k)
        for k, v in settings.items()
        if sum(v[d]["successes"] for d in demo_counts) == most
    )
    ranked = sorted(
        settings.items(),
        key=lambda kv: (
            -sum(kv[1][d]["successes"] for d in demo_counts),
            step_cost(kv[1][max(demo_counts)]),
        ),
    )
    return {
        "best_successes": {str(d): best[d] for d in demo_counts},
        "within_noise": [
            {"size": list(k[0]), "setting": k[1], "min_p": p, "step_cost": c} for c, k, p in within
        ],
        "recommended": {"size": list(within[0][1][0]), "setting": within[0][1][1]}
        if within
        else None,
        "most_successes": {"size": list(top[0][1][0]), "setting": top[0][1][1], "successes": most},
        "top_two": [
            {"size": list(k[0]), "setting": k[1], "spec": v[max(demo_counts)]["spec"]}
            for k, v in ranked[:2]
        ],
    }


# --------------------------------------------------------------------------------------------
# the tables


def fmt(value, spec: str) -> str:
    return "—" if value is None else f"{value:{spec}}"


def ratio(value, baseline) -> str:
    return "" if value is None or not baseline else f" ({value / baseline:.2g}x)"


def summary_table(rows: list, demo_counts: list) -> str:
    """One row per setting; per demo count (in order, joined by /) its components, retained
    variance, learn time and step latency, each time with its ratio to today's default."""
    default = {
        r["demos"]: r for r in rows if tuple(r["size"]) == CAMERA and r["spec"][0] == "variance"
    }
    per = " / ".join(str(d) for d in demo_counts)
    lines = [
        f"| size | components | n ({per} demos) | retained variance | learn s (x default) | "
        f"step ms p50 (x default) | "
        + " | ".join(f"success, {d} demos" for d in demo_counts)
        + " |",
        "|---|---|---:|---:|---:|---:|" + "---:|" * len(demo_counts),
    ]
    settings = {}
    for r in rows:
        settings.setdefault((tuple(r["size"]), r["setting"]), {})[r["demos"]] = r
    for (size, setting), by in settings.items():
        cells = [
            size_label(size),
            setting,
            " / ".join(str(by[d]["components"]) for d in demo_counts),
            " / ".join(f"{100 * by[d]['retained_variance']:.1f}%" for d in demo_counts),
            " / ".join(
                fmt(by[d]["learn_s"], ".3g")
                + ratio(by[d]["learn_s"], default.get(d, {}).get("learn_s"))
                for d in demo_counts
            ),
            " / ".join(
                fmt(by[d]["step_ms_p50"], ".3g")
                + ratio(by[d]["step_ms_p50"], default.get(d, {}).get("step_ms_p50"))
                for d in demo_counts
            ),
        ]
        cells += [f"{by[d]['successes']}/{by[d]['episodes']}" for d in demo_counts]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def full_table(rows: list) -> str:
    """One row per learned setting; a capped row's learn time is its relearn's, the
    probe at the retained variance beside it; a row whose n another setting of its size
    already had names it (the same model, evaluated once)."""
    lines = [
        (
            "| task | demos | expert noise | size | setting | n | retained variance | learn s "
            "| step ms p50 | success | 95% CI | collisions | mean route distance (m) | gate |"
        ),
        "|---|---:|---|---|---|---:|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    for r in rows:
        ci = r["success_ci95"]
        setting = r["setting"]
        if r.get("probe_s") is not None:
            setting += f" (probe {r['probe_s']:.3g} s)"
        if r.get("same_model_as"):
            setting += f" (= {r['same_model_as']})"
        lines.append(
            f"| {r['task']} | {r['demos']} | {r['noise']} | {size_label(r['size'])} | {setting} | {r['components']} | "
            f"{100 * r['retained_variance']:.1f}% | {r['learn_s']:.3g} | {fmt(r['step_ms_p50'], '.3g')} | "
            f"{r['successes']}/{r['episodes']} | {100 * ci[0]:.0f}–{100 * ci[1]:.0f}% | {fmt(r['collisions'], 'd')} | "
            f"{fmt(r['mean_route_distance_m'], '.2f')} | {100 * r['gate_fire_rate']:.1f}% |"
        )
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------


def main(argv=None) -> int:
    parser = bench_parser(
        __doc__,
        "defaults_sweep.json",
        "3 demonstrations, sizes 15x20 and 30x40, 5 and 20 components, 3 episodes, one "
        "learn each, the pallet task with 2 demonstrations and 2 episodes",
    )
    parser.add_argument(
        "--demos",
        type=ints_list,
        default=[3, 10],
        help="demonstration counts, comma-separated (default 3,10)",
    )
    parser.add_argument(
        "--sizes",
        type=sizes_list,
        default=[(15, 20), (30, 40), (60, 80), (120, 160)],
        help="image sizes learned from, HxW comma-separated (default 15x20,30x40,60x80,120x160; "
        "120x160 is the camera, learned without --resize)",
    )
    parser.add_argument(
        "--components",
        type=ints_list,
        default=[5, 10, 20, 40],
        help="fixed component counts (default 5,10,20,40)",
    )
    parser.add_argument(
        "--variance", type=float, default=0.95, help="the retained variance rows (default 0.95)"
    )
    parser.add_argument(
        "--cap",
        type=positive_int,
        default=40,
        help="the capped row: min(n at --variance, CAP) components (default 40)",
    )
    parser.add_argument(
        "--episodes", type=positive_int, default=20, help="held-out episodes (default 20)"
    )
    parser.add_argument(
        "--pallet-demos",
        type=positive_int,
        default=10,
        help="demonstrations of the pallet task (default 10)",
    )
    parser.add_argument(
        "--pallet-noises",
        type=noises_list,
        default=["default", "0"],
        help="the pallet expert's action noise, one memory each: default (mlr collect's) or one "
        "std for all three (default: default,0; with its default noise the expert collides)",
    )
    parser.add_argument("--no-pallet", action="store_true", help="skip the pallet task")
    parser.add_argument(
        "--work", type=Path, help="keep the memories here (default: a temporary folder)"
    )
    args = parser.parse_args(argv)
    if args.quick:
        args.demos, args.sizes, args.components = [3], [(15, 20), (30, 40)], [5, 20]
        args.episodes, args.repeats, args.pallet_demos = 3, 1, 2
    pallet_episodes = 2 if args.quick else args.episodes
    import mlr

    session = Session()
    specs = component_specs(args.components, args.variance, args.cap)
    with contextlib.ExitStack() as stack:
        work = args.work or Path(
            stack.enter_context(tempfile.TemporaryDirectory(prefix="mlr-defaults-"))
        )
        work.mkdir(parents=True, exist_ok=True)
        collections, rows = [], []
        for demos in args.demos:
            root = work / f"route-{demos}"
            collections.append(collect_demos(root, "route", demos))
            log(
                f"collected {demos} route demonstrations: {collections[-1]['samples']} samples, expert success "
                f"{collections[-1]['expert_successes']}/{demos} ({collections[-1]['seconds']:.0f} s)"
            )
            rows += sweep_memory(
                root, work, demos, "route", args.sizes, specs, args.episodes, args.repeats
            )
        choice = recommend(rows, args.demos)
        pallet_rows = []
        if not args.no_pallet:
            for noise in args.pallet_noises:
                root = work / f"pallet-{args.pallet_demos}-{noise}"
                collections.append(
                    collect_demos(
                        root,
                        "pallet",
                        args.pallet_demos,
                        None if noise == "default" else [float(noise)] * 3,
                    )
                )
                log(
                    f"collected {args.pallet_demos} pallet demonstrations ({noise} noise): "
                    f"{collections[-1]['samples']} samples, expert success "
                    f"{collections[-1]['expert_successes']}/{args.pallet_demos}"
                )
                for top in choice["top_two"]:
                    pallet_rows += sweep_memory(
                        root,
                        work,
                        args.pallet_demos,
                        "pallet",
                        [tuple(top["size"])],
                        [tuple(top["spec"])],
                        pallet_episodes,
                        args.repeats,
                        noise=noise,
                    )
    summary = summary_table(rows, args.demos)
    details = full_table(rows + pallet_rows)
    rec = choice["recommended"]
    recommendation = (
        (
            f"recommended: --resize {size_label(rec['size'])}, {rec['setting']} components (the cheapest "
            f"step among {len(choice['within_noise'])} settings not worse than the best, one-sided Fisher "
            f"p >= 0.05 at every demo count; best {choice['best_successes']})"
        )
        if rec
        else "no recommendation"
    )
    most = choice["most_successes"]
    recommendation += (
        f"; the cheapest with the most successes ({most['successes']} summed over the demo "
        f"counts): --resize {size_label(most['size'])}, {most['setting']} components"
    )
    memories = "\n".join(
        f"- {c['task']}, {c['episodes']} demonstrations, noise {c['noise']}: {c['samples']} samples, "
        f"expert success {c['expert_successes']}/{c['episodes']}"
        for c in collections
    )
    text = (
        f"## mlr learn defaults for the forklift (route task, held-out seeds {EVAL_SEED}..)\n\n{summary}\n\n"
        f"{recommendation}\n\n## the demonstrations\n\n{memories}\n\n## every run\n\n{details}\n"
    )
    print(text)
    report = {
        "machine": machine_info(mlr.cpu_info()),
        "options": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        "collections": collections,
        "rows": rows,
        "pallet_rows": pallet_rows,
        "choice": choice,
    }
    session.write_report(args.json, report)
    markdown = Path(args.json).with_suffix(".md")
    markdown.write_text(text + f"\n(total {report['total_seconds']:.0f} s)\n")
    log(f"wrote {markdown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
