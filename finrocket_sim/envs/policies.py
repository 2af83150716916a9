"""Policies for the rig's environments, and the registry the controllers join.

A policy is a callable ``policy(time_step) -> action`` (an array matching the
environment's action spec); a policy factory builds one for an environment:
``factory(env, seed) -> policy``. `POLICIES` maps names to factories: ``zero`` (fins
neutral) and ``random`` (uniform within the action bounds) are here; the project's
controllers ``lqr`` and ``pid`` join through `register_policy` when
`finrocket_sim.envs.controllers` is imported (the package does), converting the
observation (`euler_from_attitude` turns the ``attitude`` observation into 3-2-1 angles)
into the controller's measurement.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import dm_env
import numpy as np

from finrocket_sim.core.errors import UserError

__all__ = ["POLICIES", "EpisodeResult", "Policy", "PolicyFactory", "euler_from_attitude",
           "make_policy", "random_policy", "register_policy", "run_episode", "zero_policy"]

Policy = Callable[[dm_env.TimeStep], np.ndarray]
PolicyFactory = Callable[[dm_env.Environment, int], Policy]


def zero_policy(env: dm_env.Environment, seed: int = 0) -> Policy:
    """Fins (or channels) at zero every step."""
    del seed  # deterministic
    spec = env.action_spec()
    action = np.zeros(spec.shape, dtype=spec.dtype)
    return lambda time_step: action.copy()


def random_policy(env: dm_env.Environment, seed: int = 0) -> Policy:
    """Independent uniform draws within the action bounds, its own generator (seed)."""
    spec = env.action_spec()
    rng = np.random.default_rng(seed)
    low, high = np.broadcast_to(spec.minimum, spec.shape), np.broadcast_to(spec.maximum,
                                                                            spec.shape)
    return lambda time_step: rng.uniform(low, high).astype(spec.dtype)


#: policy name -> factory(env, seed)
POLICIES: dict[str, PolicyFactory] = {"zero": zero_policy, "random": random_policy}


def register_policy(name: str, factory: PolicyFactory) -> None:
    """Add a policy factory (a controller adapter) under a new name."""
    if name in POLICIES:
        raise ValueError(f"a policy named {name!r} is registered already")
    POLICIES[name] = factory


def make_policy(name: str, env: dm_env.Environment, seed: int = 0) -> Policy:
    """The named policy for an environment; UserError naming the registered ones."""
    if name not in POLICIES:
        raise UserError(f"unknown policy {name!r}; choose one of {', '.join(POLICIES)}")
    return POLICIES[name](env, seed)


def euler_from_attitude(attitude: np.ndarray) -> np.ndarray:
    """(phi, theta, psi) [rad] of an ``attitude`` observation (body x, body z in tunnel
    axes), R = Rz(psi) Ry(theta) Rx(phi); roll and yaw wrapped to +-pi."""
    a = np.asarray(attitude, dtype=float)
    bx, bz = a[:3], a[3:6]
    by = np.cross(bz, bx)
    theta = float(np.arcsin(np.clip(-bx[2], -1.0, 1.0)))
    return np.array([np.arctan2(by[2], bz[2]), theta, np.arctan2(bx[1], bx[0])])


@dataclass(frozen=True)
class EpisodeResult:
    """One episode: the sum of its rewards, its number of steps, the actions clipped."""

    total_reward: float
    length: int
    clipped: int


def run_episode(env: dm_env.Environment, policy: Policy, *, on_step=None) -> EpisodeResult:
    """Run one episode from reset to LAST; on_step(env) is called after reset and each step."""
    ts = env.reset()
    if on_step is not None:
        on_step(env)
    total, n = 0.0, 0
    while not ts.last():
        ts = env.step(policy(ts))
        total += float(ts.reward)
        n += 1
        if on_step is not None:
            on_step(env)
    return EpisodeResult(total, n, int(getattr(env.task, "episode_clips", 0)))
