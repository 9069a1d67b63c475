"""``quick_direction_agent512`` with two move sizes instead of the paper's one (issue 33): ±8° and
±2° about x or y, or stop (nine actions instead of five).

The direction agent walks to its classifier's mode (``results/agent_ceiling.md``).  With the paper's
±4° moves the walk loses that mode's precision twice: 20 steps of 4° do not reach the up of a
steeply tilted shape (the greedy oracle itself ends within 5° for 0.944 of the validation split),
and a walk of 4° moves ends up to about 3° from where it aims.  On the validation split the greedy
walk toward the 512-point classifier's mode ended within 5° for 0.817 with ±4°, 0.840 with ±4°/±1°,
and 0.888 with ±8°/±2°, as often as the mode itself (``experiments/agent_ceiling.py --split val
--walks``, ``results/agent_ceiling_walks.md``).  Everything else is ``quick_direction_agent512``'s:
512 points, PointNet pooled by max alone, 2,000 updates (1,000 of warm start, then 1,000 rollout
updates of 64 episodes), t_max 20, hemisphere rotations, γ 0.4, entropy 0.1, Adam at 1e-3.

Its oracle is the greedy walk in the same nine actions; the paper's 20 × 4° oracle is reported
beside it."""

from quick_direction_agent512 import get_config as agent512_config


def get_config():
    c = agent512_config()
    c["name"] = "quick_direction_agent_fine"
    c["env"]["step_degrees"] = [8.0, 2.0]
    return c
