"""`mlr improve`: corrections from a scripted expert (DAgger or intervention), round after
round, each round's model re-learned and evaluated on held-out seeds (mlr.improve)."""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
import warnings
from pathlib import Path
from typing import List

from mlr.cli.args import CliError, size
from mlr.cli.run import FORKLIFT, _expert, _make_env, _no_expert
from mlr.evaluate import SeedIgnoredWarning
from mlr.improve import MODES, improve, rounds_table
from mlr.memory import Memory
from mlr.model import Model


def seed_list(text: str) -> List[int]:
    """FIRST..LAST (both included) or seeds separated by commas."""
    match = re.fullmatch(r"\s*(-?\d+)\s*\.\.\s*(-?\d+)\s*", text)
    if match:
        first, last = int(match.group(1)), int(match.group(2))
        if last < first:
            raise argparse.ArgumentTypeError(f"expected FIRST..LAST with LAST >= FIRST, got {text!r}")
        return list(range(first, last + 1))
    try:
        return [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seeds as FIRST..LAST or 1,2,3, got {text!r}") from None


def _round_line(row: dict) -> str:
    if row.get("success_rate") is not None:
        low, high = row["success_ci95"]
        success = (f"success {row['successes']}/{row['episodes']} ({100 * row['success_rate']:.0f}%, "
                   f"95% CI {100 * low:.0f}-{100 * high:.0f}%), ")
    elif "episodes" in row:
        success = "success not reported, "
    else:
        success = ""
    ret = f"return {row['return_mean']:.1f}, " if row.get("return_mean") is not None else ""
    added = f" (+{row['corrections']} corrections, {row['takeovers']} take-overs)" if row["round"] else ""
    return f"round {row['round']}: {success}{ret}{row['samples']} samples in memory{added}"


def cmd_improve(args: argparse.Namespace) -> int:
    if args.model is None and args.memory is None:
        raise CliError("expected a MODEL file or --memory ROOT (the demonstrations)")
    card: dict = {}
    if args.model is not None:
        if not Path(args.model).is_file():
            raise CliError(f"{args.model}: no such model file")
        loaded = Model.load(args.model)
        card = loaded.card
        start = Path(args.model)
    else:
        root = Path(args.memory)
        if not root.is_dir():
            raise CliError(f"{root}: no such memory folder")
        memory = Memory.open(root)
        if memory.recordings:  # the environment the demonstrations were recorded in
            try:
                card = json.loads(memory.recordings[0].info["source"])
            except (ValueError, TypeError, KeyError):
                card = {}
        start = root
    env_id = args.env or card.get("env") or FORKLIFT
    if env_id != FORKLIFT:
        for option, value in (("--task", args.task), ("--size", args.size)):
            if value is not None:
                raise CliError(f"{option} is for the forklift ({FORKLIFT}), got --env {env_id}")
    size_ = args.size
    if size_ is None and env_id == FORKLIFT and args.model is not None:
        size_ = next((tuple(p.source_shape[:2]) for p in loaded.preprocess.parts if p.kind == "image"), None)
    task = args.task or card.get("task") or (card.get("env_kwargs") or {}).get("task")
    env = _make_env(env_id, task if env_id == FORKLIFT else None, size_)
    if args.expert:
        expert = _expert(args.expert)
    elif env_id == FORKLIFT:
        expert = None  # the forklift's own
    else:
        raise CliError(_no_expert(env_id))
    out = Path(args.out) if args.out else (start.parent / f"{start.stem}-improve" if args.model else Path("improve"))
    rounds = args.rounds
    seeds = args.seeds
    if seeds is not None and len(seeds) == 1 and rounds * args.episodes > 1:
        seeds = list(range(seeds[0], seeds[0] + rounds * args.episodes))  # the first seed, then +1 each
    root = Path(args.memory) if args.memory else Path(card.get("memory") or "")
    print(f"improving {start} on {env_id} by {args.mode}: {rounds} rounds of {args.episodes} episodes, "
          f"corrections recorded into {root}, each round evaluated on {len(args.eval_seeds)} held-out seeds "
          f"({args.eval_seeds[0]}..{args.eval_seeds[-1]})")
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SeedIgnoredWarning)  # said below, once
        rows = improve(env, expert, Path(args.model) if args.model else root, rounds=rounds, episodes=args.episodes,
                       mode=args.mode, root=args.memory, seeds=seeds, eval_seeds=args.eval_seeds, beta=args.beta,
                       beta_decay=args.beta_decay, tolerance=args.tolerance, takeover_steps=args.takeover_steps,
                       out=out, progress=not args.quiet, on_round=lambda row: print(_round_line(row), flush=True))
    for message in dict.fromkeys(w for row in rows for w in row.get("warnings", [])):
        print(f"warning: {message}", file=sys.stderr)
    print()
    print(rounds_table(rows))
    last = rows[-1]["model"]
    print(f"\nwrote {out / 'improve.json'} and each round's model ({last}: the last) in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


def add_improve_parser(sub) -> None:
    p = sub.add_parser("improve", help="correct a model with an expert (DAgger or intervention), re-learn, repeat")
    p.add_argument("model", nargs="?", metavar="MODEL",
                   help="the model to improve (re-learned with its own learn options); or give --memory only")
    p.add_argument("--memory", metavar="ROOT",
                   help="the demonstrations, where corrections are recorded and learned from (default: the "
                        "model's memory; without MODEL, the first model is learned from it with mlr learn's "
                        "defaults)")
    p.add_argument("--env", help=f"a gymnasium id, or module:id (default: the model's, else {FORKLIFT})")
    p.add_argument("--task", choices=["route", "pallet"], help="the forklift's task (default: the model's)")
    p.add_argument("--size", type=size, metavar="HxW", help="the forklift camera (default: the model's)")
    p.add_argument("--expert", metavar="MODULE:FUNCTION",
                   help="the expert, as for mlr collect, e.g. mlr.experts:cartpole (default: the forklift's own)")
    p.add_argument("--rounds", type=int, default=3, help="rounds of corrections and re-learning (default 3)")
    p.add_argument("--episodes", type=int, default=10, help="correction episodes a round (default 10)")
    p.add_argument("--mode", choices=MODES, default="dagger",
                   help="dagger: the expert labels every state the model visits; intervention: the expert takes "
                        "over where the model's gate fires or its action strays (default dagger)")
    p.add_argument("--seeds", type=seed_list, metavar="FIRST..LAST",
                   help="the correction episodes' seeds, rounds x episodes of them, or the first one "
                        "(default 2000, 2001, ...)")
    p.add_argument("--eval-seeds", type=seed_list, default=list(range(1000, 1020)), metavar="FIRST..LAST",
                   help="held-out seeds each round's model is evaluated on (default 1000..1019)")
    p.add_argument("--beta", type=float, default=0.0,
                   help="dagger: the probability of executing the expert's action in round 1 (default 0)")
    p.add_argument("--beta-decay", type=float, default=0.5, help="beta's factor each further round (default 0.5)")
    p.add_argument("--tolerance", type=float,
                   help="intervention: also take over where the model's action differs from the expert's by more "
                        "than this in some component (a discrete action: by its index; default: the gate only)")
    p.add_argument("--takeover-steps", type=int, default=10,
                   help="intervention: steps the expert drives, and are recorded, each take-over (default 10)")
    p.add_argument("-o", "--out", help="folder for improve.json and each round's model (default: MODEL-improve/ "
                                       "beside the model, or ./improve)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    p.set_defaults(run=cmd_improve)
