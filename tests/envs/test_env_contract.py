"""dm_env's own contract checks (EnvironmentTestMixin) for every task and configuration.

Episodes are cut to 0.1 s (10 control steps) through the time_limit option so that the
action sequence (25 steps) crosses two episode ends and the LAST -> FIRST rules are
exercised, while the suite stays fast.
"""

from __future__ import annotations

from absl.testing import absltest
from dm_env import test_utils

from finrocket_sim import envs

_SHORT = 0.1  # s: 10 control steps of 10 ms


def _contract_case(task: str, config: str):
    class Case(test_utils.EnvironmentTestMixin, absltest.TestCase):
        def make_object_under_test(self):
            return envs.load(task, config, seed=0, time_limit=_SHORT)

        def make_action_sequence(self):
            spec = self.environment.action_spec()
            policy = envs.POLICIES["random"](self.environment, 1)
            for _ in range(25):
                yield policy(None).astype(spec.dtype)

    Case.__name__ = Case.__qualname__ = f"TestContract_{task}_{config}"
    return Case


for _task in envs.TASKS:
    for _config in ("ideal", "rig"):
        _case = _contract_case(_task, _config)
        globals()[_case.__name__] = _case
del _case
