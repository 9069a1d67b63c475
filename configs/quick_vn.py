"""``quick`` with the encode-once Vector Neuron encoder (issue 33; ``model.encoder_type = "vn"``,
``encode_once.VNActorCritic``): each episode encodes its cloud once and every step turns the
features by the accumulated rotation, so a rollout costs one encoding per episode instead of one
per step; the warm start sees each drawn cloud in ``oracle.pretrain_views`` states along its way to
upright, all from one encoding.

The encoder: vector channels 32→64→128 on ``encode_once.vn_inputs`` (each point, the moment tensor
applied to it, and the local vectors of one Gaussian window of width 0.08, as ``quick_local``'s
local features), max-pooled along learned directions (``model.vn_pool = "max"``).  With the
encoder run once per episode the FC stack and the LSTM are a large part of the cost, so they are
narrower than ``quick``'s (FC 512→256, LSTM 256 against 1024→512, 512).  A fixed number of updates
and no time limit (no result depends on wall time).  The warm start alone, imitation of the greedy
oracle on single states for the whole run, as ``quick_local`` (``quick``'s rollout phase bought
nothing, ``results/time_to_accuracy.md``): 1,000 updates of 256 states on 32 clouds (8 states each).
Not yet tuned: the first and only run so far was on a 2-core machine loaded ~6× over (2026-12-20).
"""

from quick import get_config as quick_config


def get_config():
    c = quick_config()
    c["name"] = "quick_vn"
    c["model"].update(encoder_type="vn", encoder=[32, 64, 128], local_scales=[0.08], vn_pool="max")
    c["model"].update(fc=[512, 256], lstm=256)
    c["train"].update(num_updates=1000, time_limit_minutes=0.0)
    c["oracle"].update(pretrain_updates=1000, pretrain_batch=256, pretrain_views=8)
    c["eval"].update(every=200)
    c["checkpoint"]["every"] = 200
    return c
