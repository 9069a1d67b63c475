"""Sized for 2 CPU cores: 256 points, a narrower PointNet (3→64→128→256), wider FC 1024→512
(cheap: it runs once per cloud, not per point), LSTM 512, 32 environments per update.
Oracle guidance: 4,800 imitation updates on single random states (a warm start, 256 states each;
half of them turned part of the way toward upright, uniformly along the path), then 1,200 rollout
updates with the A2C loss plus DAgger (cross-entropy on the oracle's targets at the visited
states, weight 5).  The imitation targets are soft (a softmax over the actions' resulting errors,
τ = 1°), and an auxiliary head regresses the up vector (weight 3).  Evaluation uses the best
validation checkpoint.  A fixed 6,000 updates, no wall-clock limit (about 30 minutes on 2 cores)."""

from base import get_config as base_config


def get_config():
    c = base_config()
    c["name"] = "quick"
    c["data"].update(source="procedural", n_shapes=4000, stored_points=1024)
    c["env"].update(n_points=256)
    c["model"].update(encoder=[64, 128, 256], fc=[1024, 512], lstm=512)
    c["train"].update(num_envs=32, num_updates=6000, lr=1e-3, lr_schedule="cosine", grad_clip=1.0)
    c["train"]["aux_up_coef"] = 3.0
    # imitation of the greedy oracle: a warm start on single states, then DAgger beside A2C
    c["oracle"].update(imitation_coef=5.0, imitation_final=5.0, pretrain_updates=4800, pretrain_batch=256,
                       pretrain_near_max=1.0, soft_tau_deg=1.0)
    c["eval"].update(every=200, n_val=256)
    c["log"]["every"] = 10
    c["checkpoint"]["every"] = 200
    return c
