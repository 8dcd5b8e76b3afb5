"""TorchRL's SAC loss compiled ahead of time, once per machine (`heli train --compile`).

`torch.compile` traces `SACLoss`'s forward into one graph (it has no graph breaks) and Inductor writes it
as C++ loops, with ReLU's backward rewritten so that no bool mask is stored (`_ReluMaskAsFloat`). A plain
`torch.compile` pays that trace in every process (15 s with a warm Inductor cache, 20-45 s without,
most of a `minute` run). Here the compiled function is saved with torch's ahead-of-time API
(`aot_compile`, `save_compiled_function`; `agents.sac.aot`) and later runs load and check it in about 3 s.

The saved function checks no guards (TorchRL's loss holds objects whose guards torch cannot save), so two
things stand in for them: the file's name is a digest of what the graph was traced from (the versions,
the CPU's instruction set, the threads, the loss's modules, parameter and buffer shapes, the batch's keys
and shapes), and before a run uses a compiled loss it is checked against the eager loss on the run's
first batch, every loss term and every parameter's gradient (`agrees`); a file that fails is compiled
again, and a compile that fails (no C++ compiler, say) leaves the run eager, with one line saying so.
Random draws go through eager's operations (Inductor's `fallback_random`), so a compiled run draws the
same exploration noise as an eager one and the check compares like with like; what differs is rounding
(about 1e-7 of each term).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import torch
from tensordict import TensorDict
from torch._inductor.custom_graph_pass import CustomGraphPass

from agents.sac import aot

LOSS_TERMS = ("loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy")
"""The terms of SACLoss's output a compiled loss returns: the three summed by the update, two logged."""

RTOL = 1e-4
"""How far (relative to each tensor's largest magnitude) a compiled term or gradient may sit from eager's."""


def loss_terms(loss: torch.nn.Module, batch: TensorDict) -> tuple[torch.Tensor, ...]:
    """SACLoss's LOSS_TERMS on a batch, eagerly: the function that is compiled."""
    out = loss(batch)
    return tuple(out[k] for k in LOSS_TERMS)


def digest(loss: torch.nn.Module, batch: TensorDict) -> str:
    """The compiled file's name: what the traced graph depends on and no guard checks."""
    import tensordict
    import torchrl

    parts: list = [*aot.machine_key(), torchrl.__version__, tensordict.__version__]
    for module in (loss, loss.actor_network, loss.qvalue_network):  # (the networks are not submodules)
        parts += [(n, type(m).__qualname__, m.extra_repr()) for n, m in module.named_modules()]
    parts += [sorted(map(str, loss.in_keys)), sorted(map(str, loss.out_keys))]  # (TorchRL's order varies)
    parts += [(n, tuple(p.shape), str(p.dtype), p.requires_grad) for n, p in loss.named_parameters()]
    parts += [
        (n, tuple(b.shape), str(b.dtype), b.tolist() if b.ndim == 0 else None)
        for n, b in loss.named_buffers()
    ]
    parts += sorted((str(k), tuple(v.shape), str(v.dtype)) for k, v in batch.items(True, True))
    return aot.digest(parts)


def agrees(compiled: Callable, loss: torch.nn.Module, batch: TensorDict) -> bool:
    """Whether `compiled(loss, batch)` gives eager's loss terms and gradients on `batch` (within RTOL), both
    from the same random state. Leaves no gradient behind and the random state as it found it."""
    params = [p for p in loss.parameters() if p.requires_grad]
    state = torch.get_rng_state()
    results = []
    try:
        for fn in (loss_terms, compiled):
            torch.set_rng_state(state)
            for p in params:
                p.grad = None
            terms = fn(loss, batch.clone())
            sum(terms[:3]).backward()
            results.append([t.detach() for t in terms] + [p.grad for p in params])
    finally:
        torch.set_rng_state(state)
        for p in params:
            p.grad = None
    for a, b in zip(*results, strict=True):
        if (a is None) != (b is None):
            return False
        if a is not None and not (a - b).abs().max() <= RTOL * max(a.abs().max().item(), 1e-12):
            return False
    return True


class _ReluMaskAsFloat(CustomGraphPass):
    """ReLU's backward `where(relu(x) <= 0, 0, g)` as `g * sign(relu(x))` in the joint graph (exact, since
    relu(x) >= 0), so that what the backward keeps of each ReLU is a float tensor, not a bool mask.

    Left alone, AOTAutograd saves the mask (the smaller tensor), and Inductor's C++ kernels store bool
    tensors very slowly here (torch 2.13: `(x + b) <= 0` on a (2, 256, 64) tensor took 514 us compiled
    against 41 us eager, where `torch.relu(x + b) * 2 + 1` took 39 us): at `minute`'s size the masks were
    half of the compiled forward (3.9 ms a batch against 1.6 ms with this pass)."""

    def __call__(self, graph: torch.fx.Graph) -> None:
        aten = torch.ops.aten
        for node in list(graph.nodes):
            if node.target != aten.where.self:
                continue
            mask, zero, grad = node.args
            if not (
                isinstance(mask, torch.fx.Node)
                and mask.target == aten.le.Scalar
                and mask.args[1] == 0
                and isinstance(mask.args[0], torch.fx.Node)
                and mask.args[0].target == aten.relu.default
                and isinstance(zero, torch.fx.Node)
                and zero.target == aten.full.default
                and zero.args[1] == 0.0
            ):
                continue
            relu = mask.args[0]
            with graph.inserting_before(node):
                sign = graph.call_function(aten.sign.default, (relu,))
                sign.meta["val"] = relu.meta["val"]
                product = graph.call_function(aten.mul.Tensor, (grad, sign))
                product.meta["val"] = node.meta["val"]
            node.replace_all_uses_with(product)
            graph.erase_node(node)
        graph.eliminate_dead_code()

    def uuid(self) -> str:
        return f"heli-mj relu mask as float {aot.FORMAT}"


def _note(message: str) -> None:
    print(f"heli train: {message}", file=sys.stderr, flush=True)


class CompiledLoss:
    """`loss(batch)` through the compiled graph, as a TensorDict of LOSS_TERMS.

    The first call loads the compiled file for this loss and batch from `directory` (default `cache_dir()`),
    or compiles and saves it, and checks it (`agrees`); a run whose compile fails trains eager
    (`self.compiled` says which). Every later batch must have the first one's size.
    """

    def __init__(self, loss: torch.nn.Module, directory: Path | None = None,
                 note: Callable[[str], None] = _note) -> None:  # fmt: skip
        self.loss, self.directory, self.note = loss, directory, note
        self.compiled: bool | None = None
        self._fn: Callable | None = None
        self._batch_size: torch.Size | None = None

    def __call__(self, batch: TensorDict) -> TensorDict:
        if self._fn is None:
            self._batch_size = batch.batch_size
            self._fn = self._prepare(batch)
        elif batch.batch_size != self._batch_size:
            raise ValueError(
                f"the loss was compiled for batches of {list(self._batch_size)}, not {list(batch.batch_size)}"
            )
        return TensorDict(dict(zip(LOSS_TERMS, self._fn(self.loss, batch), strict=True)), batch_size=[])

    def _prepare(self, batch: TensorDict) -> Callable:
        self.loss.target_entropy  # noqa: B018  SACLoss registers this buffer on first use: before tracing
        path = (self.directory or aot.cache_dir()) / f"sac_loss-{digest(self.loss, batch)}.bin"
        fn = aot.load_or_compile(
            path,
            lambda: aot.compile_function(
                loss_terms,
                (self.loss, batch),
                fallback_random=True,
                joint_custom_post_pass=_ReluMaskAsFloat(),
            ),
            lambda fn: agrees(fn, self.loss, batch),
            self.note,
            "SAC loss",
            "training with the eager loss",
        )
        self.compiled = fn is not None
        return loss_terms if fn is None else fn
