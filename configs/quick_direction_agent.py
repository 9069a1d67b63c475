"""The paper's agent on the direction classifier's encoding (issue 33; ``model.encoder_type =
"direction"``, ``encode_once.DirectionActorCritic``).

Each episode encodes its cloud once: the direction classifier's network (``quick_direction``'s:
256 points with local surface features, PointNet 64→128→512 pooled by max and mean, FC 512→256,
218 directions) gives a distribution over up directions in the cloud's principal frame.  Every
step turns it by the accumulated rotation (one 3×3 product) and the heads read it in the observed
frame: its mode, the mode above the start's horizon, and for each of the five actions the angle
that move leaves to either mode and its expected angle; then an FC layer, the LSTM (128) and the
actor and critic.  The paper's environment: ±4° about x or y or stop, t_max 20, hemisphere
rotations, started from the cloud as given.

Training: a warm start of 1,000 updates on single states (each drawn cloud encoded once and seen
in 8 states along its way to upright, the soft imitation of the greedy oracle on each), then 1,000
rollout updates of 64 episodes with the A2C losses and the imitation of the oracle at the visited
states (``quick``'s weights).  Throughout, the classifier's cross-entropy on each encoding
(``train.direction_coef``; one random sign flip of the frame, turned by up to 10°, as
``make_direction_trainer`` trains the classifier).  A fixed 2,000 updates, no wall-clock limit.

The rollouts matter here: after the warm start alone (update 1,000) the agent scored 0.590 within
15° on validation; 250 rollout updates later, 0.906 (``results/quick_direction_agent.md``).
"""

from quick import get_config as quick_config


def get_config():
    c = quick_config()
    c["name"] = "quick_direction_agent"
    c["model"].update(encoder_type="direction", encoder=[64, 128, 512], fc=[512, 256], head_fc=[128], lstm=128,
                      pool="max_mean", local_scales=[0.08], directions=3)
    c["train"].update(num_envs=64, num_updates=2000, aux_up_coef=0.0, direction_coef=1.0)
    c["direction"].update(tau_deg=10.0, jitter_deg=10.0, reflect=True)
    c["oracle"].update(pretrain_updates=1000, pretrain_batch=512, pretrain_views=8)
    c["eval"].update(every=250)
    c["checkpoint"]["every"] = 250
    return c
