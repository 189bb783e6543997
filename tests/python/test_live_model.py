"""Swapping a model while it is in use: _core.LiveModel queried from several threads
while another swaps models in, and MLRPolicy.swap beside a controller's calls. Each
answer must come from one whole model; the oracle is that model answering alone."""

import threading

import numpy as np
import pytest

import mlr
from mlr import _core

from conftest import structured

D, MODELS = 48, 4


def models_of(rng):
    """MODELS models reading the same (D,) input, each with its own eigenspace and
    memory; the first output names the model, the second the stored sample."""
    out = []
    for i in range(MODELS):
        X = structured(rng, 60, D, rank=6, dtype=np.float32)
        e = mlr.learn(X, n_components=3 + i)
        Y = np.column_stack([np.full(len(X), i), np.arange(len(X))]).astype(np.float32)
        r = _core.Recognizer(e, inputs=X, outputs=Y, novelty_threshold=float("inf"))
        out.append(mlr.Model.from_recognizer(r))
    return out


def test_each_answer_comes_from_one_whole_model_while_another_thread_swaps(rng):
    models = models_of(rng)
    live = _core.LiveModel(models[0]._core)
    queries = structured(rng, 200, D, rank=6, dtype=np.float32)
    done = threading.Event()
    failures = []

    def swapper():
        while not done.is_set():
            live.swap(models[(live.generation + 1) % MODELS]._core)

    def reader():
        seen = set()
        for q in queries:
            recognition, verdict, generation = live.recognize(q)
            seen.add(generation)
            alone = models[generation % MODELS].recognize(q)
            if (recognition.consensus != alone.consensus or list(recognition.output) != list(alone.output)
                    or recognition.output[0] != generation % MODELS or verdict is not None):
                failures.append((generation, recognition.output, alone.output))
        failures.extend([] if len(seen) > 1 else ["a reader saw no swap"])

    threads = [threading.Thread(target=swapper)] + [threading.Thread(target=reader) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads[1:]:
        t.join()
    done.set()
    threads[0].join()
    assert failures == []
    assert live.generation > 0


def test_a_swap_to_a_model_that_reads_other_inputs_is_refused_and_the_model_stays(rng):
    models = models_of(rng)
    live = _core.LiveModel(models[0]._core)
    X = structured(rng, 40, D + 1, rank=4, dtype=np.float32)
    other = mlr.Model.from_recognizer(_core.Recognizer(mlr.learn(X, n_components=2), inputs=X,
                                                       outputs=np.zeros((40, 2), np.float32)))
    with pytest.raises(ValueError, match=f"the new model reads .* {D + 1}, the current one .* {D}"):
        live.swap(other._core)
    assert live.generation == 0
    policy = mlr.MLRPolicy(models[0])
    with pytest.raises(ValueError, match="MLRPolicy.swap: the new model reads"):
        policy.swap(other)
    assert policy.model is models[0]


def test_the_policy_swaps_between_calls_keeping_its_own_options(rng):
    models = models_of(rng)
    policy = mlr.MLRPolicy(models[0], rule="smsd", safe_action=[9, 9])
    q = structured(rng, 1, D, rank=6, dtype=np.float32)[0]
    assert policy(q)[0] == 0
    assert policy.swap(models[1]) is models[0]
    assert policy.model is models[1] and policy(q)[0] == 1
    assert policy.recognizer.rule == "smsd" and list(policy.recognizer.safe_output) == [9, 9]
    assert models[1].recognizer.rule == "vote"  # the model keeps its own options


def test_a_policy_called_in_one_thread_while_another_swaps(rng):
    models = models_of(rng)
    policy = mlr.MLRPolicy(models[0])
    queries = structured(rng, 300, D, rank=6, dtype=np.float32)
    done = threading.Event()

    def swapper():
        i = 0
        while not done.is_set():
            i += 1
            policy.swap(models[i % MODELS])

    t = threading.Thread(target=swapper)
    t.start()
    answered = set()
    try:
        for q in queries:
            action = policy(q)
            which = int(action[0])
            answered.add(which)
            np.testing.assert_array_equal(action, models[which].recognize(q).output)
    finally:
        done.set()
        t.join()
    assert len(answered) > 1  # the swaps did happen while it drove
