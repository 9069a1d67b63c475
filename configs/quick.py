"""Sized for 2 CPU cores: 256 points, a narrower PointNet (3→64→128→256), FC 256→128, LSTM 128,
32 environments per update.  Oracle guidance: 4,000 imitation updates on single random states
(a warm start, 256 states each), then 1,400 rollout updates with the A2C loss plus DAgger
(cross-entropy on the oracle's action at the visited states, weight 5) and an auxiliary up-vector
regression.  Evaluation uses the best validation checkpoint.
Trains in under 30 minutes of wall time on 2 cores."""

from base import get_config as base_config


def get_config():
    c = base_config()
    c["name"] = "quick"
    c["data"].update(source="procedural", n_shapes=4000, stored_points=1024)
    c["env"].update(n_points=256)
    c["model"].update(encoder=[64, 128, 256], fc=[256, 128], lstm=128)
    c["train"].update(num_envs=32, num_updates=5400, lr=1e-3, lr_schedule="cosine", grad_clip=1.0,
                      time_limit_minutes=29.0)
    c["train"]["aux_up_coef"] = 1.0
    # imitation of the greedy oracle: a warm start on single states, then DAgger beside A2C
    c["oracle"].update(imitation_coef=5.0, imitation_final=5.0, pretrain_updates=4000, pretrain_batch=256)
    c["eval"].update(every=200, n_val=256)
    c["log"]["every"] = 10
    c["checkpoint"]["every"] = 200
    return c
