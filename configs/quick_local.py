"""``quick`` cut to its warm start (issue 12, time to accuracy), with local surface
features (``model.local_scales``, ``networks.local_shape``): each point enters the PointNet with the
shape of the surface around it, which lifted the direction classifier by 0.09-0.14 within 15° at
equal updates (``results/ablation_direction_local.md``).

The warm start alone: imitation of the greedy oracle on single random states for the whole run
(``quick``'s best checkpoint came from its warm start; its rollout phase bought nothing,
``results/time_to_accuracy.md``), on a cosine schedule over 1,800 updates (about 6 minutes on 2
CPU cores), with no wall-clock limit; ``-o train.num_updates=2900 -o
oracle.pretrain_updates=2900`` fills the ten minutes.  Everything else is ``quick``'s.  Measured
on 2026-12-17 (README, issue 12): 0.911 / 0.885 / 0.733 on the procedural test split after 6.2
minutes, 0.929 / 0.903 / 0.763 after ten.
"""

from quick import get_config as quick_config


def get_config():
    c = quick_config()
    c["name"] = "quick_local"
    c["model"]["local_scales"] = [0.08]
    c["train"].update(num_updates=1800)
    c["oracle"].update(pretrain_updates=1800)
    c["eval"].update(every=300)
    c["checkpoint"]["every"] = 300
    return c
