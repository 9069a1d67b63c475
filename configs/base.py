"""Defaults: every valid configuration key lives here.  Other configs start from this one.

A config file defines ``get_config()`` returning a nested dict.  Keys not present here are errors.
"""


def get_config():
    return {
        "name": "base",
        "seed": 0,
        "data": {
            # "procedural" (the built-in library, built and cached on first use), a dataset name
            # such as "sh3d" (resolved to data/sh3d.npz), or a path to a .npz cache.
            "source": "procedural",
            "scan": "complete",  # complete | partial | single (procedural source only)
            "n_shapes": 2000,  # procedural source only
            "stored_points": 2048,  # points kept per cloud in the cache
            "library_seed": 0,  # seed of the procedural shapes
            # several sources with weights instead of data.source, e.g.
            # [{"source": "procedural", "scan": "partial", "weight": 1.0}, {"source": "sh3d", "weight": 2.0}];
            # an entry may set any key above; clouds are resampled to stored_points (data/sources.py)
            "mixture": [],
        },
        # training-time perturbations of the drawn clouds (a2c.augment_clouds); 0 = off
        "augment": {
            "noise_std": 0.0,  # gaussian jitter, in unit radii
            "scale": 0.0,  # per-axis scale factor exp(U[-scale, scale])
            "density": 0.0,  # uneven density: points drawn with weight exp(k p·d), k ~ U[0, density]
            # a missing part: the points within r ~ U[0, cutout] of a random point are left out
            "cutout": 0.0,
            # scenes: the probability that a drawn cloud is set beside (or on) another upright one
            # (a2c.compose_clouds)
            "compose": 0.0,
        },
        "env": {
            "step_degrees": [4.0],  # ω; several values give a multi-scale action set
            # ω as a function of the step t (env.schedule_scales): [] = fixed; "decreased" (the paper's
            # Table 3: 8°/4°/2° for steps 1–6/7–12/13–20 with step_degrees [4]) or [[n_steps, scale], ...]
            "step_schedule": [],
            "t_max": 20,
            "mu": 0.001,
            "reward_better": 5.0,
            "reward_worse": -1.0,
            "rotations": "hemisphere",  # hemisphere | sphere | cube (the 24 turns between signed axes) | none
            # the frame an episode starts from: identity (the cloud as given, the paper) | pca (its
            # principal axes, in one of four sign variants; env.start_state)
            "start": "identity",
            "n_points": 2048,  # points the agent sees, resampled from the cache every draw
        },
        "model": {
            # actor_critic | basenet | direction (the direction classifier: one pass, a distribution
            # over directions_grid's up vectors); each is a class of upright_jax/models.py
            "kind": "actor_critic",
            "encoder": [64, 128, 1024],
            "fc": [512, 256, 128],
            "lstm": 128,
            "norm": "layer",  # layer | none
            # rematerialise the encoder in the backward pass: saves memory only with sparse_grad =
            # False or pool = max_mean (pointnet_maxpool already keeps just the cloud and indices)
            "remat": False,
            # exact gradient through the PointNet layers + max-pool that needs only the winning
            # point of each channel (networks.pointnet_maxpool); False = plain autodiff
            "sparse_grad": True,
            # a 6-way head on the first pass: which signed axis of the observed (principal) frame
            # is up; trained with train.axis_coef, used by eval.coarse = "axis"
            "axis_head": False,
            # the one-pass networks' pooling over points: max (PointNet) | max_mean (max and mean
            # concatenated: a max-pool sees the envelope, the same upright and upside down for a box,
            # a mean sees where the points are)
            "pool": "max",
            # model.kind = "direction": the grid of up directions it scores (networks.direction_grid;
            # 3 = 218 directions about 14° apart, covering radius 12.6°)
            "directions": 3,
            # model.kind = "direction": an ensemble of classifiers (networks.DirectionEnsemble), each
            # {"encoder", "fc", "pool", "norm", "sparse_grad", "n_points"}, their distributions averaged, member k
            # on the first n_points of env.n_points; built by checkpoint.export_ensemble; [] = one
            "members": [],
            # each point sees, beside its coordinates, the shape of the surface around it in a
            # Gaussian window of each of these widths, in units of the cloud's radius
            # (networks.local_shape: the offset from the window's centroid and its covariance;
            # 0.08 spans about ten of 256 points); [] = the coordinates alone
            "local_scales": [],
            # an edge convolution (DGCNN's EdgeConv, networks.EdgeConv) of these widths on each
            # point's edge_k nearest points, its output beside the point's input to the PointNet;
            # [] = none
            "edge": [],
            "edge_k": 16,
            # model.kind = "direction": the fraction of the FC stack's outputs zeroed in training
            # (networks.FCStack, as PointNet's classifier does); 0 = none; evaluation never drops
            "dropout": 0.0,
            # the agent's encoder (model.kind = "actor_critic"): pointnet (the paper's, run on the
            # observed cloud at every step) | vn (encode_once.VNActorCritic: a Vector Neuron encoder whose
            # features turn with the cloud, so each episode encodes its cloud once and every step turns
            # the features by the accumulated rotation; model.encoder then counts vector channels and
            # model.local_scales adds encode_once.vn_inputs' local vectors) | frame (encode_once.FrameEncoder,
            # encoded once per episode the same way; model.encoder is then its PointNet's widths) |
            # direction (encode_once.DirectionActorCritic: the direction classifier's distribution over
            # up directions, encoded once and turned; model.encoder, fc, pool, local_scales and
            # directions are the classifier's, model.head_fc the heads' FC stack before the LSTM)
            "encoder_type": "pointnet",
            "head_fc": [128],
            # encoder_type = "vn": the pool over points, max (encode_once.VNEncoder: per channel the point furthest
            # along a learned direction, gradient at the winners only) | mean (gradient at every point)
            "vn_pool": "max",
            # encoder_type = "frame" (encode_once.FrameEncoder: a PointNet on the cloud in its principal
            # frame, each of the four sign flips, its vectors turned back and averaged): how many vectors
            "frame_vectors": 32,
        },
        "train": {
            "num_envs": 4,  # environments (episodes) per update
            "num_updates": 100000,
            "lr": 1e-3,
            "weight_decay": 0.0,
            "lr_schedule": "constant",  # constant | step | cosine
            "lr_decay_every": 10000,  # updates, for "step"
            "lr_decay_factor": 0.7,
            "grad_clip": 0.0,  # global-norm clip; 0 disables
            "gamma": 0.4,
            "entropy_coef": 0.1,
            "policy_coef": 1.0,
            "value_coef": 1.0,
            # auxiliary regression of the up vector in the observed frame (L2, like BaseNet's loss)
            # from the LSTM state; 0 = off (the paper)
            "aux_up_coef": 0.0,
            # model.encoder_type = "direction": weight of the direction classifier's cross-entropy
            # on the episode's encoding (a2c.direction_encoding_loss)
            "direction_coef": 1.0,
            # cross-entropy of the axis head (model.axis_head) on the warm start's unturned states
            "axis_coef": 0.0,
            "time_limit_minutes": 0.0,  # stop early after this wall time; 0 = no limit
            # stop after this update (0 = run to num_updates); the schedule still spans num_updates,
            # so a short run is the first part of the full one (ablations)
            "stop_at_update": 0,
            # a model or run to take the network's parameters from (a fine-tuning start: a fresh
            # optimiser and schedule); "" = a random start.  Its layers must match model.*
            "init_from": "",
            # devices to train on, data parallel (upright_jax/parallel.py; --devices): num_envs and
            # oracle.pretrain_batch are the global batch, split evenly among them; 1 = one device,
            # as before; 0 = every device of every process (a multi-host run uses all of them).
            # Not part of a run's fingerprint: --resume may change it.
            "devices": 1,
        },
        "oracle": {
            # Imitation of the greedy oracle at the states the agent visits (DAgger).
            "imitation_coef": 0.0,  # weight of the cross-entropy on the oracle's action; 0 = off
            "imitation_final": 0.0,  # the weight decays linearly to this ...
            "imitation_decay_updates": 0,  # ... over this many updates (0: stays at imitation_coef)
            "a2c_start": 0,  # A2C losses are off before this update (imitation warm start)
            "behaviour_mix": 0.0,  # probability that the executed action is the oracle's
            # Warm start before the rollouts: this many imitation updates on single random states
            # (one network pass per sample, pretrain_batch samples per update), a fraction
            # pretrain_near_frac of them turned most of the way toward upright.
            "pretrain_updates": 0,
            "pretrain_batch": 256,
            "pretrain_near_frac": 0.5,
            # ... to within this fraction of their initial tilt (uniform in [0, near_max])
            "pretrain_near_max": 0.25,
            # ... on pretrain_batch / pretrain_views drawn clouds, each rotated once and seen in
            # pretrain_views states along its way to upright; an encode-once encoder
            # (model.encoder_type = "vn") encodes each cloud once for all of them; 1 = one state per cloud
            "pretrain_views": 1,
            # imitation targets (warm start and DAgger): 0 = the oracle's action (one-hot); > 0 = a
            # softmax over the actions' resulting errors with this temperature in degrees
            # (E.oracle_targets)
            "soft_tau_deg": 0.0,
        },
        # model.kind = "direction": cross-entropy against a soft target over the grid,
        # q_j ∝ exp(-(1 - cos θ_j) / (1 - cos tau_deg)), θ_j the angle of direction j from the true up
        "direction": {
            "tau_deg": 10.0,
            # the observed (principal) frame turned by a random rotation of up to this many degrees,
            # so that an unsteady principal axis does not matter
            "jitter_deg": 10.0,
            # a random sign flip of each observed axis (mirror images: up stays up), 8 variants
            "reflect": True,
            # at test time the eight sign flips of the observed frame, their distributions averaged
            # (the answer is then the same for every sign of the principal axes)
            "symmetrize": True,
        },
        "eval": {
            "every": 500,  # updates between validation runs (best checkpoint)
            "n_val": 256,  # validation samples (fixed rotations)
            # how an episode's first frame is chosen at test time (models.coarse_start): none | head
            # (the auxiliary up head's guess) | snap (that guess snapped to a principal axis) | axis
            # (the axis head's choice); validation, eval and the orient tool use it
            "coarse": "none",
            # mixture labels to validate on (data/sources.py); [] = every source's val split
            "val_sources": [],
            "batch": 64,
        },
        "log": {"every": 20},
        "checkpoint": {"every": 1000, "keep": 2},
    }
