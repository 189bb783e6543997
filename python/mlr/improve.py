"""Corrections from a scripted expert (`mlr improve`): the model drives, the expert's
command is recorded where it drove (DAgger) or where it strayed (intervention), and the
model is re-learned from demonstrations and corrections together, round after round.

DAgger (Ross, Gordon and Bagnell, 2011): every state the model visits is labelled with
the expert's command; with beta > 0 the expert's own action is executed with
probability beta (decaying each round), so the first rounds stay near the expert's
states. Intervention: the model drives until its novelty gate fires or its action
differs from the expert's by more than a tolerance; the expert then takes over for a few
steps, and only those steps are recorded. The closed loop is mlr.evaluate.run_episodes
(one loop for evaluation and corrections); the corrections are recordings of
mlr.corrections.CorrectionRecorder, beside the demonstrations in the memory.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable, List, Optional, Sequence, Tuple, Union

import numpy as np

from mlr.collect import _values, action_label, schema_of
from mlr.corrections import CorrectionRecorder, is_correction
from mlr.evaluate import env_name, run_episodes, success_count
from mlr.experts import expert_caller, expert_name, resolve_expert
from mlr.memory import Memory
from mlr.model import Model
from mlr.policy import MLRPolicy
from mlr.view import View

__all__ = ["MODES", "improve", "learn_options_of", "rounds_table"]

_PathLike = Union[str, "os.PathLike[str]"]
MODES = ("dagger", "intervention")
DEFAULT_ROLLOUT_SEED = 2000  # corrections start here: demonstrations from 0, evaluation from 1000
DEFAULT_EVAL_SEEDS = range(1000, 1020)


# ---- re-learning the way the model was learned ----

def learn_options_of(model: Model) -> dict:
    """The Model.learn options that learn `model` again the way it was learned: its
    inputs with their weights (each image as an mlr.View with its colour conversion,
    crop and size), outputs, number of components (the count it kept, not the rule
    that chose it: the card records the count), method, consensus rule, novelty
    gate and watch."""
    card = model.card
    pre = model.preprocess
    options: dict = {"outputs": card.get("outputs") or None,
                     "n_components": int(model.eigenspace.n_components),
                     "method": (card.get("learned") or {}).get("method", "auto"),
                     "rule": model.recognizer.rule}
    threshold = model.recognizer.novelty_threshold
    options["novelty_threshold"] = None if threshold is None or not np.isfinite(threshold) else float(threshold)
    alone = pre.kind == "image"  # one image alone, learned as bytes: no weight

    def view(part) -> Union[View, Tuple[str, float]]:
        if part.kind != "image":
            return (part.channel, float(part.weight))
        return View(part.channel, None if alone else float(part.weight), color=part.color, crop=part.crop,
                    resize=tuple(part.output_shape[:2]), normalize=bool(part.normalize))

    options["inputs"] = [view(p) for p in pre.parts]
    if model.watch is not None:
        options["watch"] = [name for name, _ in model.watch.channels]
        options["watch_threshold"] = float(model.watch.threshold)
        options["watch_steps"] = int(model.watch.steps)
        options["watch_clearance"] = float(model.watch.clearance)
    return options


# ---- the policy that drives while the expert teaches ----

class _Teacher:
    """The model's policy with the expert beside it, for run_episodes: the expert is
    called at every step, in order (stateful experts see every state), its command is
    recorded as a correction where the mode says, and the action executed is the
    model's, or the expert's (perturbed, as collect executes it) under beta or during a
    take-over."""

    def __init__(self, env, policy: MLRPolicy, call: Callable, perturb: Optional[Callable], *, mode: str,
                 root: Path, schema, seeds: Sequence[int], discrete: bool, beta: float, tolerance: Optional[float],
                 takeover_steps: int, rng: np.random.Generator, source: dict, model_name: Optional[str]) -> None:
        self.env, self.policy, self.call, self.perturb = env, policy, call, perturb
        self.mode, self.root, self.schema, self.seeds = mode, root, schema, list(seeds)
        self.discrete, self.beta, self.tolerance, self.takeover_steps = discrete, beta, tolerance, takeover_steps
        self.rng, self.source, self.model_name = rng, source, model_name
        self.rate = float(env.metadata.get("render_fps") or 0)
        self.episode = -1
        self.recorder: Optional[CorrectionRecorder] = None
        self.left = 0  # steps the expert still drives in this take-over
        self.step = 0
        self.gated, self.last = False, None
        self.counts = {"queries": 0, "corrections": 0, "takeovers": 0, "expert_steps": 0, "recordings": []}

    def _open(self) -> None:
        seed = self.seeds[self.episode]
        label = f"correction-{self.source['round']:02d}-{seed:06d}" if seed >= 0 else \
            f"correction-{self.source['round']:02d}-n{-seed:06d}"
        self.recorder = CorrectionRecorder(self.root, self.schema, mode=self.mode, label=label,
                                           model=self.model_name, rate_hz=self.rate,
                                           extra=dict(self.source, seed=seed, step=self.step))

    def _close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
            if self.recorder.path is not None:
                self.counts["recordings"].append(str(self.recorder.path))
            self.recorder = None

    def reset(self, observation) -> None:
        self._close()
        self.episode += 1
        self.left, self.step = 0, 0
        if self.mode == "dagger":
            self._open()

    def __call__(self, observation):
        label = self.call(self.env, observation)
        action = self.policy(observation)
        self.gated, self.last = self.policy.gated, self.policy.last
        self.counts["queries"] += 1
        if self.mode == "dagger":
            drive = self.beta > 0 and self.rng.random() < self.beta
        else:
            if self.left == 0 and self._strays(action, label):
                self.counts["takeovers"] += 1
                self.left = self.takeover_steps
                self._open()
            drive = self.left > 0
        if self.recorder is not None:
            clean = action_label(label, self.discrete)
            time_stamp = self.step / self.rate if self.rate > 0 else float(self.step)
            self.recorder.append(_values(observation, self.schema), clean, time_stamp=time_stamp)
            self.counts["corrections"] += 1
        if self.mode == "intervention" and self.left > 0:
            self.left -= 1
            if self.left == 0:
                self._close()
        self.step += 1
        if drive:
            self.counts["expert_steps"] += 1
            if self.perturb is not None:
                return self.perturb(label)
            return int(np.asarray(label).reshape(-1)[0]) if self.discrete else label
        return action

    def _strays(self, action, label) -> bool:
        if self.policy.gated:
            return True
        if self.tolerance is None:
            return False
        difference = np.abs(np.asarray(action, np.float64).reshape(-1) - np.asarray(label, np.float64).reshape(-1))
        return bool(difference.max(initial=0.0) > self.tolerance)


# ---- the rounds ----

def _summary_row(result: dict) -> dict:
    s = result["summary"]
    return {"success_rate": s["success_rate"], "successes": s["successes"], "episodes": s["episodes"],
            "success_ci95": s["success_ci95"], "return_mean": s["return_mean"], "return_ci95": s["return_ci95"]}


def _seeds(values, what: str) -> List[int]:
    try:
        out = [int(v) for v in values]
    except (TypeError, ValueError):
        raise ValueError(f"improve: expected {what} as integers, got {values!r}") from None
    if not out:
        raise ValueError(f"improve: expected at least one of {what}, got none")
    return out


def improve(
    env,
    expert,
    model_or_memory: Union[Model, Memory, _PathLike],
    *,
    rounds: int = 3,
    episodes: int = 10,
    mode: str = "dagger",
    root: Optional[_PathLike] = None,
    seeds: Optional[Sequence[int]] = None,
    eval_seeds: Optional[Sequence[int]] = DEFAULT_EVAL_SEEDS,
    beta: float = 0.0,
    beta_decay: float = 0.5,
    tolerance: Optional[float] = None,
    takeover_steps: int = 10,
    learn_options: Optional[dict] = None,
    policy_options: Optional[dict] = None,
    max_steps: Optional[int] = None,
    out: Optional[_PathLike] = None,
    seed: int = 0,
    progress: bool = True,
    on_round: Optional[Callable[[dict], None]] = None,
) -> List[dict]:
    """Improves a model with corrections from an expert, for `rounds` rounds of
    `episodes` closed-loop episodes each, re-learning after every round.

    env: a gymnasium environment or an id. expert: a callable or a ``module:function``
    spec (mlr.experts' conventions: called as expert(env), expert(env, observation) or
    expert(observation); None: the forklift's scripted expert, for the forklift; called at every step of every episode, in order, so a stateful
    expert sees every state; with ``perturb(action)``, what it executes is perturbed as
    in mlr.collect, what is recorded is clean). model_or_memory: an mlr.Model or its
    file (re-learned with ``learn_options_of(model)``), or a Memory or its root of
    demonstrations (the first model learned with ``learn_options``). root: the memory
    the corrections are recorded into and re-learned from (default: the model's memory,
    its card's, or the given memory); it grows by one recording per episode (dagger) or
    take-over (intervention), marked as corrections (mlr.corrections).

    mode: "dagger" (every visited state labelled) or "intervention" (the expert takes
    over for `takeover_steps` steps, all recorded, where the model's novelty gate fires
    or, with a tolerance, where the model's action and the expert's differ by more than
    `tolerance` in some component; a Discrete action differs by its index). beta: the
    probability of executing the expert's action in round 1 of dagger, times
    beta_decay each further round. seeds: the correction episodes' seeds, rounds x
    episodes of them (default 2000, 2001, ...); eval_seeds: held-out seeds on which each
    round's model is evaluated (default 1000..1019; None: no evaluation); they must not
    overlap. learn_options: Model.learn options, over those of the model. policy_options:
    MLRPolicy options (a Discrete action space votes). out: a folder for each round's
    model (model-round-K.mlr) and improve.json (the rounds, rewritten after each).
    on_round: called with each round's row as it is done.

    Returns one row per round, round 0 the model before corrections: success (rate,
    count, 95% Wilson interval; None where the environment never reports it) and
    return (mean, 95% t-interval) on eval_seeds, samples in the memory, expert labels
    (the memory's samples: demonstrations and corrections), expert queries (labels plus
    the expert calls that only checked the model), the round's corrections, take-overs,
    steps the expert drove, and the correction episodes' own success.
    """
    import gymnasium

    if isinstance(env, str):
        env = gymnasium.make(env)
    if mode not in MODES:
        raise ValueError(f"improve: mode must be one of {MODES}, got {mode!r}")
    for name, value, low in (("rounds", rounds, 1), ("episodes", episodes, 1), ("takeover_steps", takeover_steps, 1)):
        if not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"improve: expected {name} an integer >= {low}, got {value!r}")
    for name, value in (("beta", beta), ("beta_decay", beta_decay)):
        if not (0.0 <= float(value) <= 1.0):
            raise ValueError(f"improve: expected {name} in [0, 1], got {value}")
    if beta > 0 and mode != "dagger":
        raise ValueError(f"improve: beta is DAgger's mixture (mode 'dagger'), got beta={beta} with mode {mode!r}")
    if tolerance is not None and not (np.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"improve: expected tolerance >= 0 or None, got {tolerance}")
    if tolerance is not None and mode != "intervention":
        raise ValueError(f"improve: tolerance is for mode 'intervention', got mode {mode!r}")
    seeds = _seeds(range(DEFAULT_ROLLOUT_SEED, DEFAULT_ROLLOUT_SEED + rounds * episodes) if seeds is None else seeds,
                   "seeds")
    if len(seeds) != rounds * episodes:
        raise ValueError(f"improve: expected rounds x episodes = {rounds} x {episodes} = {rounds * episodes} seeds, "
                         f"got {len(seeds)}")
    eval_seeds = None if eval_seeds is None else _seeds(eval_seeds, "eval_seeds")
    if eval_seeds is not None and set(eval_seeds) & set(seeds):
        both = sorted(set(eval_seeds) & set(seeds))
        raise ValueError(f"improve: the evaluation seeds must be held out, but {len(both)} are correction seeds too "
                         f"(first {both[0]})")
    expert = resolve_expert(env, expert, "improve")
    call = expert_caller(expert)
    perturb = getattr(expert, "perturb", None)
    schema = schema_of(env)
    discrete = isinstance(env.action_space, gymnasium.spaces.Discrete)

    # the starting model, the memory, and the options to learn again with
    options = dict(learn_options or {})
    if isinstance(model_or_memory, (Memory, str, os.PathLike)) and not (
            isinstance(model_or_memory, (str, os.PathLike)) and Path(model_or_memory).is_file()):
        memory_root = Path(model_or_memory.root if isinstance(model_or_memory, Memory) else model_or_memory)
        model, model_name = None, None
    else:
        model = model_or_memory if isinstance(model_or_memory, Model) else Model.load(model_or_memory)
        model_name = str(model_or_memory) if not isinstance(model_or_memory, Model) else None
        options = {**learn_options_of(model), **options}
        if root is None and not model.card.get("memory"):
            raise ValueError("improve: the model's card names no memory: give root=, the demonstrations' folder")
        memory_root = Path(model.card["memory"]) if root is None else Path(root)
    root = memory_root if root is None else Path(root)
    if not root.is_dir():
        raise ValueError(f"improve: expected the memory of demonstrations at {root}, found no folder")
    memory = Memory.open(root)
    if not memory.recordings:
        raise ValueError(f"improve: {root} holds no recordings to learn from")
    recorded = [(c.name, c.kind, tuple(c.shape)) for c in memory.recordings[0].schema.channels]
    given = [(c.name, c.kind, tuple(c.shape)) for c in schema.channels]
    if recorded != given:
        raise ValueError(f"improve: the memory's recordings have channels {recorded}, but {env_name(env)} gives "
                         f"{given}: record corrections in the memory of this environment")
    if model is None:
        model = Model.learn(memory, **options)
    policy_options = {"discrete": discrete, **(policy_options or {})}
    out = None if out is None else Path(out)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)

    rows: List[dict] = []
    queries = 0
    demonstrations = sum(len(r) for r in memory.recordings if not is_correction(r.info.get("source", "")))

    def finish(row: dict, model: Model, k: int) -> None:
        if out is not None:
            row["model"] = str(model.save(out / f"model-round-{k}.mlr"))
        if eval_seeds is not None:
            result = run_episodes(env, lambda env: MLRPolicy(model, **policy_options), eval_seeds,
                                  name=f"round {k}", progress=progress, max_steps=max_steps)
            row.update(_summary_row(result), warnings=result["warnings"])
        rows.append(row)
        if out is not None:
            _write_rounds(out / "improve.json", rows, setup)
        if on_round is not None:
            on_round(row)

    setup = {"env": env_name(env), "expert": expert_name(expert), "mode": mode, "rounds": rounds,
             "episodes": episodes, "beta": beta, "beta_decay": beta_decay, "tolerance": tolerance,
             "takeover_steps": takeover_steps, "memory": str(root), "seeds": [seeds[0], seeds[-1]],
             "eval_seeds": None if eval_seeds is None else [eval_seeds[0], eval_seeds[-1]],
             "learn_options": {k: list(v) if isinstance(v, tuple) else v for k, v in options.items()},
             "demonstration_samples": demonstrations}
    finish({"round": 0, "samples": len(memory), "expert_labels": len(memory), "expert_queries": len(memory),
            "corrections": 0, "takeovers": 0, "expert_steps": 0, "beta": None, "rollout_success": None}, model, 0)
    for k in range(1, rounds + 1):
        round_seeds = seeds[(k - 1) * episodes:k * episodes]
        round_beta = beta * beta_decay ** (k - 1)
        source = {"env": env_name(env), "expert": expert_name(expert), "round": k}
        teacher = _Teacher(env, MLRPolicy(model, **policy_options), call, perturb, mode=mode, root=root,
                           schema=schema, seeds=round_seeds, discrete=discrete, beta=round_beta,
                           tolerance=tolerance, takeover_steps=takeover_steps, rng=rng, source=source,
                           model_name=model_name if k == 1 else (rows[-1].get("model") or f"round {k - 1}"))
        try:
            rollouts = run_episodes(env, lambda env: teacher, round_seeds, name=f"correcting, round {k}",
                                    progress=progress, max_steps=max_steps)
        finally:
            teacher._close()
        queries += teacher.counts["queries"]
        memory = Memory.open(root)
        model = Model.learn(memory, **options)
        counted = success_count(rollouts["episodes"])
        finish({"round": k, "samples": len(memory), "expert_labels": len(memory),
                "expert_queries": demonstrations + queries, "corrections": teacher.counts["corrections"],
                "takeovers": teacher.counts["takeovers"], "expert_steps": teacher.counts["expert_steps"],
                "beta": round_beta if mode == "dagger" else None,
                "rollout_success": None if counted is None else counted[0] / counted[1],
                "recordings": len(teacher.counts["recordings"])}, model, k)
    return rows


def _write_rounds(path: Path, rows: List[dict], setup: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({"setup": setup, "rounds": rows}, indent=2))
    os.replace(tmp, path)


def rounds_table(rows: List[dict]) -> str:
    """The rounds as a Markdown table: success (95% Wilson interval), mean return
    (95% t-interval), samples in the memory, corrections, expert queries."""
    lines = ["| round | success | 95% CI | return, mean (95% CI) | samples in memory | corrections | take-overs "
             "| expert queries |", "|---:|---:|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        if r.get("success_rate") is not None:
            success = f"{r['successes']}/{r['episodes']} ({100 * r['success_rate']:.0f}%)"
            ci = f"{100 * r['success_ci95'][0]:.0f}–{100 * r['success_ci95'][1]:.0f}%"
        else:
            success, ci = ("not reported" if "episodes" in r else "not evaluated"), "—"
        if r.get("return_mean") is not None:
            interval = r.get("return_ci95")
            ret = f"{r['return_mean']:.1f}" + (f" ({interval[0]:.1f} to {interval[1]:.1f})" if interval else "")
        else:
            ret = "—"
        lines.append(f"| {r['round']} | {success} | {ci} | {ret} | {r['samples']} | {r['corrections']} | "
                     f"{r['takeovers']} | {r['expert_queries']} |")
    return "\n".join(lines)
