"""The direction classifier: the full-sphere model of the orient tool (issue 8).

One pass of a PointNet on the cloud seen in its principal frame (``env.start = "pca"``) gives a
distribution over 218 up directions of that frame (``networks.direction_grid(3)``, about 14° apart:
the six signed axes, the edge and corner diagonals and what lies between), trained by cross-entropy
against a soft target 10° wide (``a2c.make_direction_trainer``).  Supervised, so an update costs
one network pass per cloud instead of a 20-step rollout.  Mirror images and small turns of the
principal frame are augmentation; at test time the eight sign flips of the frame are averaged
(``direction.symmetrize``).  (Until 2026-12-17 its answer was refined by the hemisphere agent,
``assets/models/orient_tilted``: the cascade, retired since.)

Data: the full-sphere model's mixture (procedural complete + partial, the Sweet Home 3D training
split complete + partial); FlightGear is left out on purpose: all of it stays the held-out real
collection.  The mean over points is pooled beside the max (``model.pool = "max_mean"``): a max-pool
sees the envelope, which is the same upright and upside down for a box, a mean sees where the mass
is.  The best checkpoint is chosen on the Sweet Home 3D validation split (complete and partial),
never on a test split.
"""

from orient import get_config as orient_config


def get_config():
    c = orient_config()
    c["name"] = "orient_direction"
    c["model"].update(kind="direction", encoder=[64, 128, 512], fc=[512, 256], pool="max_mean", directions=3)
    c["train"].update(num_envs=64, num_updates=20000, lr=1e-3, lr_schedule="cosine", grad_clip=1.0, aux_up_coef=0.0)
    c["oracle"].update(imitation_coef=0.0, imitation_final=0.0, pretrain_updates=0)
    c["direction"].update(tau_deg=10.0, jitter_deg=10.0, reflect=True, symmetrize=True)
    c["eval"].update(every=500, n_val=400, val_sources=["sh3d", "sh3d_partial"], coarse="none")
    c["log"]["every"] = 50
    c["checkpoint"]["every"] = 500
    return c
