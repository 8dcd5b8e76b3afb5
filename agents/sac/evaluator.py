"""The training's 27-start evaluations, in the training process or in a process beside it.

`heli train` evaluates its policy every eval_every frames. In the training process (`--eval-workers 0`) the
updates wait for it; with `--eval-workers 1` (the default) one spawned process flies it on the core that
training leaves idle (training uses one torch thread), while the next iteration collects and updates. Either
way the result is recorded at a fixed point (the iteration that started it, or the next one), so a seed gives
the same training, the same evaluations and the same checkpoints whatever the machine's load.
"""

from __future__ import annotations

import logging
import multiprocessing
import multiprocessing.connection
import os
import signal
import threading
from concurrent.futures import Future, ProcessPoolExecutor

import numpy as np
import torch

from agents.evaluate import evaluate
from agents.metrics import summarize
from agents.sac.config import TrainConfig
from agents.sac.policy import SACPolicy, build_actor_net


def evaluate_actor(
    actor_net: torch.nn.Module, policy_cfg: dict, cfg: TrainConfig, progress: bool = False
) -> dict:
    """The 27-start evaluation on --task, or on every task of --tasks with their episodes counted together
    (each episode then names its task; `per_task` holds each task's summary)."""
    policy = SACPolicy(
        actor_net.eval(), policy_cfg["obs_keys"], np.asarray(policy_cfg["obs_scale"]), name="sac"
    )
    docs = {
        task: evaluate(policy, task, seed=cfg.seed, progress=progress,
                       task_kwargs={"action_mode": cfg.action_mode, "reward": cfg.reward,
                                    "airframe": cfg.airframe})[0]
        for task in cfg.tasks or (cfg.task,)
    }  # fmt: skip
    if len(docs) == 1:
        return next(iter(docs.values()))
    episodes = [{**e, "task": task} for task, doc in docs.items() for e in doc["episodes"]]
    return {"tasks": list(docs), "episodes": episodes, "summary": summarize(episodes),
            "per_task": {task: doc["summary"] for task, doc in docs.items()}}  # fmt: skip


def _start_worker() -> None:
    """A worker's start: Ctrl-C and SIGTERM are the training process's to handle (it finishes its iteration
    and records the evaluation; a SIGTERM sent to the whole group reaches the worker too), the worker ends with the training process however that ends (a kill
    too), one torch thread, TorchRL's INFO lines held back."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_exit_with, args=(parent.sentinel,), daemon=True).start()
    torch.set_num_threads(1)
    logging.getLogger("torchrl").setLevel(logging.WARNING)


def _exit_with(parent_sentinel: int) -> None:
    """In the worker: wait until the training process is gone, then exit (a killed training process would
    otherwise leave its worker waiting for work that never comes)."""
    multiprocessing.connection.wait([parent_sentinel])
    os._exit(0)


def _evaluate_weights(weights: dict, policy_cfg: dict, cfg_json: dict, progress: bool = False) -> dict:
    """The evaluation of an actor with these weights, built afresh (in the worker, or in this process). It is
    built on the meta device, so that no initialisation draws from torch's random stream: in the training
    process that stream is the training's."""
    with torch.device("meta"):
        net = build_actor_net(policy_cfg["obs_dim"], policy_cfg["action_dim"], tuple(policy_cfg["hidden"]))
    net = net.to_empty(device="cpu")
    net.load_state_dict(weights)
    return evaluate_actor(net, policy_cfg, TrainConfig.from_json(cfg_json), progress)


def _ready() -> None:
    """In the worker: nothing; submitted first, so that the worker starts (imports) while training builds."""


class Evaluations:
    """Starts evaluations of actor weights and hands back their documents as Futures.

    workers = 0: `start` evaluates at once, in this process (with a progress bar if asked). workers = 1: one
    spawned process evaluates while this one trains on; the Future's `result()` waits for it. Use as a
    context manager, or `close()` it: the worker is shut down.
    """

    def __init__(self, workers: int, progress: bool = False) -> None:
        self.progress = progress
        self._pool = None
        if workers:
            self._pool = ProcessPoolExecutor(
                max_workers=1,
                mp_context=multiprocessing.get_context("spawn"),  # no fork of a process that holds torch
                initializer=_start_worker,
            )
            self._pool.submit(_ready)

    @property
    def in_background(self) -> bool:
        """Whether evaluations run in a worker process."""
        return self._pool is not None

    def start(self, weights: dict, policy_cfg: dict, cfg: TrainConfig) -> Future:
        """Start the evaluation of the actor with these weights (a state dict the caller no longer changes;
        see evaluate_actor); a Future of its document."""
        if self._pool is None:
            done: Future = Future()
            done.set_result(_evaluate_weights(weights, policy_cfg, cfg.to_json(), self.progress))
            return done
        return self._pool.submit(_evaluate_weights, weights, policy_cfg, cfg.to_json())

    def close(self) -> None:
        """Stop the worker (an evaluation still running is finished and dropped)."""
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> Evaluations:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
