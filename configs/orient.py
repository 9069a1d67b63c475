"""The shipped full-sphere model (assets/models/orient): any orientation, upside down included.

Full-sphere rotations (uniform over SO(3)) in training and evaluation, an action set of ±4° and
±16° turns about the observed x and y axes (9 actions; the greedy oracle reaches 1.000 within 5°
under sphere rotations in 20 steps, results/oracle_ceiling.txt), trained on a mixture of
complete and partial clouds of the procedural library and of the Sweet Home 3D training split.
FlightGear is left out on purpose: all of it is the held-out real collection that this model never
saw.  Episodes start from the cloud's principal axes in one of four sign variants
(``env.start = "pca"``), so the agent sees each shape in four canonical poses instead of any
pose of SO(3); test-time augmentation runs the four variants.  Augmentation: jitter, per-axis scale, uneven density.  Otherwise the ``quick`` recipe
(oracle warm start, then rollouts with A2C + DAgger), longer.  The best checkpoint is chosen on the
Sweet Home 3D validation split (complete and partial), never on a test split.
"""

from base import get_config as base_config


def get_config():
    c = base_config()
    c["name"] = "orient"
    c["data"].update(source="procedural", n_shapes=4000, stored_points=1024, mixture=[
        {"source": "procedural", "scan": "complete", "weight": 1.0},
        {"source": "procedural", "scan": "partial", "weight": 1.0},
        {"source": "sh3d", "weight": 1.5},
        {"source": "sh3d_partial", "weight": 1.5},
    ])
    c["augment"].update(noise_std=0.01, scale=0.15, density=1.5)
    c["env"].update(n_points=256, rotations="sphere", step_degrees=[4.0, 16.0], start="pca")
    c["model"].update(encoder=[64, 128, 256], fc=[1024, 512], lstm=512)
    c["train"].update(num_envs=32, num_updates=16000, lr=1e-3, lr_schedule="cosine", grad_clip=1.0)
    c["train"]["aux_up_coef"] = 3.0
    c["oracle"].update(imitation_coef=5.0, imitation_final=5.0, pretrain_updates=14000, pretrain_batch=256,
                       pretrain_near_max=1.0, soft_tau_deg=1.0)
    c["eval"].update(every=500, n_val=400, val_sources=["sh3d", "sh3d_partial"])
    c["log"]["every"] = 20
    c["checkpoint"]["every"] = 500
    return c
