"""``quick_direction_agent`` at 512 points, its PointNet pooled by max alone (issue 33).

The same agent and training as ``configs/quick_direction_agent.py`` (2,000 updates: 1,000 of warm
start, then 1,000 rollout updates of 64 episodes), with two changes:

- 512 points per cloud instead of 256: the classifier's mode is more precise, which is what the
  agent's 5° accuracy waits on (``results/agent_ceiling.md``);
- ``model.pool = "max"`` instead of ``"max_mean"``: the max-pool alone has the exact sparse
  gradient of ``networks.pointnet_maxpool`` (the winning point of each channel), where the mean sends
  gradient to every point through the widest layer.

Together, twice the points cost about as much per update as the 256-point recipe
(``results/bench_train.md``, one run), and the agent is more precise
(``results/quick_direction_agent.md``)."""

from quick_direction_agent import get_config as direction_agent_config


def get_config():
    c = direction_agent_config()
    c["name"] = "quick_direction_agent512"
    c["env"]["n_points"] = 512
    c["model"]["pool"] = "max"
    return c
