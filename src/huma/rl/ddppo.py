"""DD-PPO (Wijmans et al. 2020) on torch.distributed: one process per worker, launched by ``torchrun``.

- Backend: NCCL when the worker's device is CUDA, gloo otherwise. A single process (no
  ``WORLD_SIZE`` in the environment, or ``WORLD_SIZE=1``) runs without a process group, so the
  same command works on 1 process, on ``torchrun --nproc_per_node 2`` and on several nodes.
- Every worker collects its own rollout; gradients are averaged with one all-reduce per
  minibatch step, so all replicas stay identical (they start identical by a broadcast).
- **Straggler preemption**: once a fraction ``sync_frac`` (Falcon: 0.6) of the workers has
  finished its rollout, the others stop collecting early, but never before
  ``min_fraction`` (habitat: 0.25) of the rollout. The count lives in a ``TCPStore`` beside the
  process group (port ``MASTER_PORT + 1``), keyed by the update number. When every rank runs on
  this machine, that store listens on 127.0.0.1 only; it listens on every interface only when
  the launcher says the run spans several machines (``store_is_local``).
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import socket
from collections.abc import Mapping
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch import nn

LOOPBACK = "127.0.0.1"


@dataclass
class DistContext:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    store: dist.TCPStore | None = None

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def init_distributed(device: torch.device, timeout_s: float = 120.0) -> DistContext:
    """Join the process group described by torchrun's environment (or run alone)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistContext()
    rank, local_rank = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    backend = "nccl" if device.type == "cuda" else "gloo"
    timeout = datetime.timedelta(seconds=timeout_s)
    if not dist.is_initialized():
        dist.init_process_group(backend, timeout=timeout)
    store = straggler_store(int(os.environ["MASTER_PORT"]) + 1, world, rank == 0, timeout)
    return DistContext(rank, world, local_rank, store)


def store_is_local(environ: Mapping[str, str]) -> bool:
    """True when the launcher puts every rank on this machine: ``MASTER_ADDR`` is a loopback
    address, or torchrun's ``LOCAL_WORLD_SIZE`` (ranks on this node) equals ``WORLD_SIZE``."""
    address = environ.get("MASTER_ADDR", "")
    try:
        loopback = address == "localhost" or ipaddress.ip_address(address).is_loopback
    except ValueError:  # a host name
        loopback = False
    return loopback or environ.get("LOCAL_WORLD_SIZE") == environ.get("WORLD_SIZE")


def straggler_store(port: int, world: int, is_master: bool, timeout: datetime.timedelta,
                    environ: Mapping[str, str] = os.environ) -> dist.TCPStore:
    """The straggler count's ``TCPStore``: rank 0 listens on 127.0.0.1 for a single-node run, and on
    every interface (the others reach it at ``MASTER_ADDR``) when the run spans several machines."""
    if not store_is_local(environ):
        return dist.TCPStore(environ["MASTER_ADDR"], port, world, is_master=is_master, timeout=timeout)
    listen_fd = socket.create_server((LOOPBACK, port)).detach() if is_master else None
    return dist.TCPStore(LOOPBACK, port, world, is_master=is_master, timeout=timeout, master_listen_fd=listen_fd)


def shutdown(ctx: DistContext) -> None:
    if ctx.distributed and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()


def broadcast_module(module: nn.Module, ctx: DistContext) -> None:
    """Make every rank's weights equal to rank 0's.

    Each tensor is received into a copy and written back with ``copy_``: a collective writes
    without moving the tensor's version counter, which ``EncoderConv2d`` reads to know that its
    rewritten kernel is stale."""
    if ctx.distributed:
        with torch.no_grad():
            for t in module.state_dict().values():
                received = t.clone()
                dist.broadcast(received, src=0)
                t.copy_(received)


def all_reduce_gradients(params: list[nn.Parameter], ctx: DistContext) -> None:
    """Average the gradients of ``params`` over all ranks in one flat all-reduce."""
    if not ctx.distributed:
        return
    grads = [p.grad if p.grad is not None else torch.zeros_like(p) for p in params]
    flat = torch.cat([g.reshape(-1) for g in grads])
    dist.all_reduce(flat)
    flat /= ctx.world_size
    offset = 0
    for p, g in zip(params, grads):
        k = g.numel()
        chunk = flat[offset:offset + k].view_as(g)
        if p.grad is None:
            p.grad = chunk.clone()
        else:
            p.grad.copy_(chunk)
        offset += k


def all_reduce_mean(values: dict[str, float], ctx: DistContext) -> dict[str, float]:
    """Mean of scalar statistics over ranks (identity on one process)."""
    if not ctx.distributed or not values:
        return values
    keys = sorted(values)
    t = torch.tensor([values[k] for k in keys], dtype=torch.float64)
    dist.all_reduce(t)
    return {k: float(v) / ctx.world_size for k, v in zip(keys, t)}


def all_reduce_sum(t: torch.Tensor, ctx: DistContext) -> torch.Tensor:
    if ctx.distributed:
        t = t.clone()
        dist.all_reduce(t)
    return t


class StragglerPreemption:
    """Decides when a worker may cut its rollout short (DD-PPO §3, Falcon ``sync_frac`` 0.6)."""

    def __init__(self, ctx: DistContext, num_steps: int, sync_frac: float = 0.6, min_fraction: float = 0.25):
        if not 0.0 < sync_frac <= 1.0:
            raise ValueError(f"ddppo.sync_frac must be in (0, 1], got {sync_frac}")
        self.ctx, self.sync_frac = ctx, sync_frac
        self.min_steps = int(num_steps * min_fraction)

    def should_stop(self, update: int, step: int) -> bool:
        if not self.ctx.distributed or step < self.min_steps:
            return False
        done = self.ctx.store.add(f"done.{update}", 0)
        return done >= self.sync_frac * self.ctx.world_size

    def finished(self, update: int) -> None:
        if self.ctx.distributed:
            self.ctx.store.add(f"done.{update}", 1)
