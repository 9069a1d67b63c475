"""The value-greedy full-sphere agent (``model.kind = "scorer"``, upright_jax/scorer.py).

A critic learns the tilt of a view from upright (regression, and a ranking of each shape's view
near upright against its rivals upside down and on its sides); the agent looks around (162
icosphere directions and the six principal axes scored in one pass), then refines the best three
with greedy ±2°/±8° turns about the observed x and y axes while a turn lowers the critic's tilt,
for at most t_max = 20 moves.  Same data as ``orient``: complete and partial clouds of the
procedural library and of the Sweet Home 3D training split, with augmentation; FlightGear is held
out entirely.  The best checkpoint is chosen on the Sweet Home 3D validation split.
"""

from orient import get_config as orient_config


def get_config():
    c = orient_config()
    c["name"] = "orient_scorer"
    c["env"].update(step_degrees=[2.0, 8.0], start="identity")
    c["model"].update(kind="scorer", encoder=[64, 128, 256], fc=[512, 256], pool="max_mean")
    c["train"].update(num_envs=32, num_updates=9000, lr=1e-3, lr_schedule="cosine", grad_clip=1.0,
                      time_limit_minutes=55.0, aux_up_coef=0.0)
    c["oracle"].update(imitation_coef=0.0, imitation_final=0.0, pretrain_updates=0)
    # each shape drawn is seen near upright and in its five rivals along the axes (upside down,
    # four sides) and two random poses; the critic regresses every view's tilt and, among the
    # eight, must rank the upright one first (listwise cross-entropy)
    # (the regression only up to 60°: views that are hard to tell apart would all be pulled to
    # their median tilt, results/ablation_scorer.md)
    c["scorer"].update(views=8, rivals=True, rank_coef=2.0, rank_tau_deg=10.0, regress_max_deg=60.0,
                       near_frac=0.5, near_max_deg=45.0, candidates=2, top_k=3)
    c["eval"].update(every=500, n_val=240, batch=48)
    return c
