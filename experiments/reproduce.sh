#!/usr/bin/env bash
# Every number in the README's results tables, in order (2 CPU cores: about 3 hours in all).
# Real collections: see README (apt-get download + dpkg -x into pkgs/).
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p results runs data
PKGS=${PKGS:-/tmp/pkgs}

# data
python -m upright_jax.data build --source sweethome3d --root "$PKGS/sweethome3d-furniture" --out data/sh3d.npz
python -m upright_jax.data build --source flightgear --root "$PKGS/flightgear-data-models" --root "$PKGS/flightgear-data-ai" --out data/flightgear.npz
# partial scans (4 views a mesh) and single scans (hemisphere and sphere poses) of the same meshes
python -m upright_jax.data build --source sweethome3d --root "$PKGS/sweethome3d-furniture" --scan partial --n-points 1024 --scans-per-mesh 4 --out data/sh3d_partial.npz
python -m upright_jax.data build --source flightgear --root "$PKGS/flightgear-data-models" --root "$PKGS/flightgear-data-ai" --scan partial --n-points 1024 --scans-per-mesh 4 --out data/flightgear_partial.npz
for rot in hemisphere sphere; do sfx=$([ $rot = sphere ] && echo _sphere || true)
  python -m upright_jax.data build --source sweethome3d --root "$PKGS/sweethome3d-furniture" --scan single --rotation $rot --n-points 1024 --out data/sh3d_single$sfx.npz
  python -m upright_jax.data build --source flightgear --root "$PKGS/flightgear-data-models" --root "$PKGS/flightgear-data-ai" --scan single --rotation $rot --n-points 1024 --out data/flightgear_single$sfx.npz
done
# 0 A.D.'s objects (apt-get download 0ad-data && dpkg -x 0ad-data_*.deb $PKGS/0ad-data)
python -m upright_jax.data build --source zeroad --root "$PKGS/0ad-data" --out data/zeroad.npz
python -m upright_jax.data build --source zeroad --root "$PKGS/0ad-data" --scan partial --n-points 1024 --scans-per-mesh 4 --out data/zeroad_partial.npz
# Sweet Home 3D's default catalog, in the application's jar (apt-get download sweethome3d && dpkg -x sweethome3d_*.deb $PKGS/sweethome3d):
# a collection no model trains on (2026-12-17)
J="$PKGS/sweethome3d/usr/share/sweethome3d/sweethome3d.jar"
python -m upright_jax.data build --source sweethome3d --root "$J" --out data/sh3d_default.npz
python -m upright_jax.data build --source sweethome3d --root "$J" --scan partial --n-points 1024 --scans-per-mesh 4 --out data/sh3d_default_partial.npz
# three collections of other domains for the leave-one-collection-out yardstick (issue 31, 2026-12-20):
# apt-get download warzone2100-data megaglest-data kicad-packages3d, dpkg -x each into $PKGS/<package> (KiCad: the
# VRML files are enough, dpkg --fsys-tarfile kicad-packages3d_*.deb | tar x -C $PKGS/kicad-packages3d --wildcards '*.wrl')
for c in warzone:warzone2100-data megaglest:megaglest-data kicad:kicad-packages3d; do n=${c%%:*}; r="$PKGS/${c#*:}"
  python -m upright_jax.data build --source $n --root "$r" --out data/$n.npz
  python -m upright_jax.data build --source $n --root "$r" --scan partial --n-points 1024 --scans-per-mesh 4 --out data/${n}_partial.npz
  python experiments/montage_collection.py data/$n.npz --out assets/montage_$n.png
done
ALL="data/sh3d.npz data/sh3d_default.npz data/flightgear.npz data/zeroad.npz data/warzone.npz data/megaglest.npz data/kicad.npz"
for n in warzone megaglest kicad; do
  python experiments/near_duplicates_prefiltered.py data/$n.npz $(echo $ALL | tr ' ' '\n' | grep -v "/$n.npz") \
    --keep-unique data/$n.npz data/${n}_unique.npz --keep-unique data/${n}_partial.npz data/${n}_partial_unique.npz \
    --md results/near_duplicates_$n.md
done
python -m upright_jax.data build --source procedural --n-shapes 10000 --n-points 2048 --out data/procedural10k.npz
python -m upright_jax.data build --source procedural --scan partial --n-shapes 4000 --n-points 1024 --out data/procedural_partial.npz
python -m upright_jax.data build --source procedural --scan single --n-shapes 4000 --n-points 1024 --out data/procedural_single.npz

# reach of the action spaces
python experiments/oracle_ceiling.py --json results/oracle_ceiling.json | tee results/oracle_ceiling.txt

# the warm-start ablation behind quick's recipe (10 short runs, about 50 minutes)
python experiments/ablate_warmstart.py --json results/ablation_warmstart.json | tee results/ablation_warmstart.txt

# quick (guided: oracle imitation) and BaseNet, on the procedural library
python -m upright_jax.train --config configs/quick.py --workdir runs/quick
python -m upright_jax.train --config configs/basenet.py --workdir runs/basenet

python experiments/eval_suite.py --checkpoint runs/quick --per-category --json results/quick.json \
  --on procedural:test procedural_partial:test procedural_single:test sh3d:all flightgear:all | tee results/quick.txt
python experiments/eval_suite.py --checkpoint runs/quick --json results/quick_on_sh3d_test.json --on sh3d:test | tee results/quick_on_sh3d_test.txt
python experiments/failure_modes.py --checkpoint runs/quick | tee results/failure_modes.txt
python experiments/render_examples.py --checkpoint runs/quick --data sh3d --split all --n 8 --out assets/examples_sh3d.png
python experiments/eval_suite.py --checkpoint runs/quick --tta 4 --json results/quick_tta4.json \
  --on procedural:test sh3d:all flightgear:all | tee results/quick_tta4.txt

# throughput
python experiments/bench_train.py --json results/bench_train.json | tee results/bench_train.txt
# time to accuracy: quick (about 30 minutes), with the Sweet Home 3D
# validation split scored at every kept checkpoint after training
python experiments/time_to_accuracy.py
python experiments/eval_suite.py --checkpoint runs/basenet --json results/basenet.json \
  --on procedural:test sh3d:all flightgear:all | tee results/basenet.txt

# the full-sphere agent (issue 8; the shipped first stage until 2026-12-16, now assets/models/orient_agent):
# train, export, evaluate (about 80 minutes of training)
python -m upright_jax.train --config configs/orient_axis.py --workdir runs/orient_axis
python -c "from upright_jax.checkpoint import export_model; export_model('runs/orient_axis/best', 'assets/models/orient_agent')"
python experiments/eval_suite.py --checkpoint assets/models/orient_agent --baselines --rotations sphere hemisphere --tta 1 4 \
  --on sh3d:test sh3d_partial:test flightgear:test flightgear_partial:test flightgear:all flightgear_partial:all \
       procedural:test procedural_partial:test sh3d_single_sphere:test flightgear_single_sphere:all \
  --json results/orient.json --md results/orient.md
# first-guess designs and TTA on the validation splits
python experiments/eval_suite.py --checkpoint assets/models/orient_agent --rotations sphere --tta 1 4 --coarse none head snap axis \
  --on sh3d:val sh3d_partial:val --json results/orient_val_designs.json --md results/orient_val_designs.md
# the same validation splits, through the one prediction path that the orient tool uses (first guesses none/snap/axis)
python experiments/eval_suite.py --checkpoint assets/models/orient_agent --on sh3d:val sh3d_partial:val flightgear:val --rotations sphere --tta 1 \
  --coarse none snap axis --md results/orient_val_unified.md --json results/orient_val_unified.json
# the same model under hemisphere rotations, its first guess kept to the upper half (orient --roughly-upright)
python experiments/eval_suite.py --checkpoint assets/models/orient_agent --on sh3d:val sh3d_partial:val flightgear:val procedural:val sh3d:test sh3d_partial:test \
  flightgear:test flightgear:all flightgear_partial:all procedural:test --rotations hemisphere --tta 1 4 \
  --coarse axis axis_upper --md results/orient_roughly_upright.md --json results/orient_roughly_upright.json
# where the shipped agent loses its points: episodes started from the true up, the best principal axis, its own guess
python experiments/refine_ceiling.py
python experiments/axis_ranker.py
# the orient tool on real files, its calibration and speed; renders
python experiments/orient_files.py --checkpoint assets/models/orient_agent --signals
python experiments/render_orient.py   # the shipped system (2026-12-16)
# grasp-and-place (issue 10)
python experiments/grasp_place.py --no-progress   # the shipped system (since 2026-12-17 the classifier with local features, alone; earlier runs: the README)

# the paper's remaining experiments (issue 11). Evaluation only, on the shipped model (a few minutes):
python experiments/error_curves.py --checkpoint assets/models/orient_agent --on sh3d:test procedural:test sh3d_partial:test \
  --rotations hemisphere sphere --tag orient
python experiments/error_curves.py --on sh3d:test procedural:test sh3d_partial:test --rotations hemisphere sphere \
  --tag orient_direction   # the shipped first stage (2026-12-16)
python experiments/qualitative.py --checkpoint assets/models/orient_agent --on sh3d:test sh3d_partial:test sh3d_single:test procedural:test --tag orient
# Training, --quick (2 CPU cores; runs are reused when finished, so a re-run only tabulates):
python experiments/table3.py --quick                       # 3 agents x ~10 min, procedural single scans
python experiments/table1.py --quick --source procedural   # 3 agents x ~10 min + 3 BaseNets x ~3 min
python experiments/table1.py --quick --source sh3d         # the same on Sweet Home 3D
# the hemisphere model (orient --checkpoint assets/models/orient_tilted; 40 min; retrained below)
python -m upright_jax.train --config configs/orient_tilted.py --workdir runs/orient_tilted_mix
python -c "from upright_jax.checkpoint import export_model; export_model('runs/orient_tilted_mix/best', 'assets/models/orient_tilted')"
python experiments/eval_suite.py --checkpoint assets/models/orient_tilted --on sh3d:test sh3d_partial:test flightgear:all \
  flightgear_partial:all procedural:test --rotations hemisphere --tta 1 4 \
  --md assets/models/orient_tilted/evaluation.md --json assets/models/orient_tilted/evaluation.json
# the direction classifier (62 min; shipped from 2026-12-16)
python -m upright_jax.train --config configs/orient_direction.py --workdir runs/orient_direction
python experiments/eval_suite.py --checkpoint runs/orient_direction/best --rotations sphere hemisphere --tta 1 --baselines \
  --on sh3d:test sh3d_partial:test flightgear:test flightgear:all flightgear_partial:all procedural:test \
       procedural_partial:test sh3d_single_sphere:test flightgear_single_sphere:all \
  --md results/evaluation_orient_direction.md --json results/evaluation_orient_direction.json
# 512 points against 256, the first 4,000 updates of the same schedule and seed (about 25 min)
python experiments/ablate_orient.py --config configs/orient_direction.py --reference runs/orient_direction --stop 4000 \
  --only points_512 --workdir runs/ablate_direction --out ablation_direction
python experiments/tiebreak_direction.py --checkpoint runs/orient_direction/best   # the resting pose as the up-or-down tie-breaker
# the shipped classifier since 2026-12-17: local surface features (issue 8). The ablation (two 4,000-update
# runs, about 30 min), the full run (52 min), the choice on validation, the export, the test splits
python experiments/ablate_orient.py --config configs/orient_direction.py --reference runs/orient_direction --stop 4000 \
  --only local_shape local_two_scales --workdir runs/ablate_direction --out ablation_direction_local
python -m upright_jax.train --config configs/orient_local.py --workdir runs/orient_local
python experiments/ensemble_direction.py --members runs/orient_direction/best runs/orient_local/best --on sh3d:val sh3d_partial:val \
  --md results/ensemble_local_val.md --json results/ensemble_local_val.json
python experiments/tiebreak_direction.py --checkpoint runs/orient_local/best --weights 0 --stem tiebreak_local_val
python -c "from upright_jax.checkpoint import export_model; export_model('runs/orient_local/best', 'assets/models/orient')"
# roughly upright inputs (orient --roughly-upright): the classifier kept to the upper half against the hemisphere agent
python experiments/eval_suite.py --checkpoint assets/models/orient --on sh3d:val sh3d_partial:val procedural:val flightgear:val \
  --rotations hemisphere --tta 1 --coarse none axis_upper --md results/roughly_upright_val.md --json results/roughly_upright_val.json
python experiments/eval_suite.py --checkpoint assets/models/orient_tilted --on sh3d:val sh3d_partial:val procedural:val flightgear:val \
  --rotations hemisphere --tta 1 --md results/roughly_upright_val_tilted.md --json results/roughly_upright_val_tilted.json
python -c "from upright_jax.config import save_json_atomic; save_json_atomic({'roughly_upright': 'orient', 'why_roughly_upright': 'see results/roughly_upright_val.md'}, 'assets/models/orient/defaults.json')"
TESTS="sh3d:test sh3d_partial:test flightgear:test flightgear:all flightgear_partial:all procedural:test procedural_partial:test"
python experiments/eval_suite.py --checkpoint assets/models/orient --on $TESTS --rotations hemisphere --tta 1 --coarse none axis_upper \
  --md results/roughly_upright_test.md --json results/roughly_upright_test.json
python experiments/eval_suite.py --checkpoint assets/models/orient_tilted --on $TESTS --rotations hemisphere --tta 1 \
  --md results/roughly_upright_test_tilted.md --json results/roughly_upright_test_tilted.json
# 0 A.D., a real collection the model of 2026-12-17 never saw
python experiments/eval_suite.py --checkpoint assets/models/orient --on zeroad:all zeroad_partial:all zeroad:test zeroad_partial:test \
  --rotations sphere --tta 1 --per-category --md results/zeroad_unseen_orient_local.md --json results/zeroad_unseen_orient_local.json
python experiments/eval_suite.py --checkpoint assets/models/orient --rotations sphere hemisphere --tta 1 --baselines \
  --on sh3d:test sh3d_partial:test flightgear:test flightgear:all flightgear_partial:all procedural:test \
       procedural_partial:test sh3d_single_sphere:test flightgear_single_sphere:all \
  --md assets/models/orient/evaluation.md --json assets/models/orient/evaluation.json
python experiments/orient_files.py --signals --out results/orient_files_local   # the tool's default since 2026-12-17
python experiments/error_curves.py --on sh3d:test procedural:test sh3d_partial:test --rotations hemisphere sphere --tag orient_local
# time to accuracy of quick_local (issue 12: quick's warm start with local features, ten minutes)
python experiments/time_to_accuracy.py --configs quick_local --out results/time_to_accuracy_quick_local --also-val
python -m upright_jax.eval --checkpoint runs/time_to_accuracy/quick_local --split test --json results/quick_local_test.json
python experiments/time_to_accuracy.py --configs quick_local -o train.num_updates=2900 -o oracle.pretrain_updates=2900 \
  --workdir runs/time_to_accuracy_10min --out results/time_to_accuracy_quick_local_10min --also-val
python -m upright_jax.eval --checkpoint runs/time_to_accuracy_10min/quick_local --split test --json results/quick_local_10min_test.json
# Table 1's partial-scan agent with local surface features (issue 11, goal 3; 2,000 updates, not time-limited)
python experiments/table1.py --quick --scans partial --models agent -o 'model.local_scales=[0.08]' -o train.time_limit_minutes=60 --tag local
python experiments/table1.py --scans partial --models agent -o 'model.local_scales=[0.08]' --tag local   # the full setting, 29 min
python experiments/fig3_omega.py --quick                   # 10 omegas x 2 seeds x ~3 min, error bars
python experiments/paper_recipe.py --quick --compare runs/time_to_accuracy/quick/metrics.jsonl   # 10 min of configs/paper.py
python experiments/paper_recipe.py --compare results/paper_recipe_quick.json   # 120 min of configs/paper.py (issue 11)
# error curves and figures of Table 1's models (agent and BaseNet on the same samples), per scan type
for scan in complete partial single; do
  src=$([ $scan = complete ] && echo procedural || echo procedural_$scan)
  python experiments/error_curves.py --checkpoint runs/table1_procedural_quick/agent_$scan \
    --basenet runs/table1_procedural_quick/basenet_$scan --on $src:test --rotations hemisphere --tag table1_$scan
  python experiments/qualitative.py --checkpoint runs/table1_procedural_quick/agent_$scan \
    --basenet runs/table1_procedural_quick/basenet_$scan --on $src:test --rotations hemisphere --tag table1_$scan
done
# ship_ensemble A B TAG EVAL: the direction classifiers A and B averaged as assets/models/orient, served alone
# and kept to the upper half for roughly upright inputs; then its
# roughly-upright validation and test figures (results/roughly_upright_TAG_{val,test}), its full evaluation
# (EVAL.md, EVAL.json), the tool on real files (results/orient_files_TAG) and the grasp experiment
ship_ensemble() {
  python -c "from upright_jax.checkpoint import export_ensemble; export_ensemble(['$1', '$2'], 'assets/models/orient')"
  python -c "from upright_jax.config import save_json_atomic; save_json_atomic({'roughly_upright': 'orient', 'why_roughly_upright': 'see results/roughly_upright_val.md, results/roughly_upright_$3_val.md'}, 'assets/models/orient/defaults.json')"
  python experiments/eval_suite.py --checkpoint assets/models/orient --on sh3d:val sh3d_partial:val procedural:val flightgear:val zeroad:val \
    --rotations hemisphere --tta 1 --coarse none axis_upper --md results/roughly_upright_$3_val.md --json results/roughly_upright_$3_val.json
  python experiments/eval_suite.py --checkpoint assets/models/orient --rotations sphere hemisphere --tta 1 --baselines \
    --on sh3d:test sh3d_partial:test flightgear:test flightgear:all flightgear_partial:all procedural:test \
         procedural_partial:test sh3d_single_sphere:test flightgear_single_sphere:all zeroad:test zeroad_partial:test \
    --md $4.md --json $4.json
  python experiments/eval_suite.py --checkpoint assets/models/orient --on sh3d:test sh3d_partial:test flightgear:test flightgear:all flightgear_partial:all procedural:test procedural_partial:test zeroad:test zeroad_partial:test \
    --rotations hemisphere --tta 1 --coarse axis_upper --md results/roughly_upright_$3_test.md --json results/roughly_upright_$3_test.json
  python experiments/orient_files.py --signals --out results/orient_files_$3
  python experiments/grasp_place.py --no-progress
}
# 0 A.D. in the mixture (issue 8): the same recipe as orient_local (55 min), then the shipped ensemble of the two
python -m upright_jax.train --config configs/orient_0ad.py --workdir runs/orient_0ad
for m in runs/orient_0ad/best runs/orient_local/best; do
  python experiments/eval_suite.py --checkpoint $m --on sh3d:val sh3d_partial:val flightgear:val flightgear_partial:val zeroad:val \
    zeroad_partial:val procedural:val procedural_partial:val --rotations sphere --tta 1 \
    --md results/select_0ad_val_$(basename $(dirname $m)).md --json results/select_0ad_val_$(basename $(dirname $m)).json
done
python experiments/ensemble_direction.py --members runs/orient_local/best runs/orient_0ad/best --on sh3d:val sh3d_partial:val \
  flightgear:val flightgear_partial:val zeroad:val zeroad_partial:val procedural:val --md results/ensemble_0ad_val.md --json results/ensemble_0ad_val.json
ship_ensemble runs/orient_local/best runs/orient_0ad/best ens results/evaluation_orient_ens2   # shipped until the fine-tune below
# geometric ambiguity of each collection, beside the shipped model (then orient_local + orient_0ad; issue 8)
python experiments/ambiguity.py --on sh3d flightgear:all zeroad procedural:test --out results/ambiguity
python -m upright_jax.eval --data sh3d --split train --rotations sphere --max-samples 600   # its fit on training furniture (README)
# TTA with each copy drawn afresh, as the orient tool does (same model)
python experiments/eval_suite.py --on sh3d:val sh3d_partial:val flightgear:val flightgear_partial:val --rotations sphere --tta 1 4 8 \
  --tta-resample --md results/tta_resample_val.md --json results/tta_resample_val.json
# a third ensemble member (issue 8; tried, not shipped: results/ensemble3_rule.md, results/ensemble3_val.md)
python -m upright_jax.train --config configs/orient_0ad.py --workdir runs/orient_0ad_s1 -o seed=1
python experiments/ensemble_direction.py --members runs/orient_local/best runs/orient_0ad/best runs/orient_0ad_s1/best --on sh3d:val \
  sh3d_partial:val flightgear:val flightgear_partial:val zeroad:val zeroad_partial:val procedural:val --md results/ensemble3_val.md --json results/ensemble3_val.json
# Sweet Home 3D's mixture weight raised, a fine-tune of orient_0ad (issue 8): the shipped ensemble since 2026-12-17 evening
python -m upright_jax.train --config configs/orient_0ad_ft.py --workdir runs/orient_0ad_ft
python experiments/ensemble_direction.py --members runs/orient_local/best runs/orient_0ad_ft/best --on sh3d:val sh3d_partial:val \
  flightgear:val flightgear_partial:val zeroad:val zeroad_partial:val procedural:val --md results/ensemble_ft_val.md --json results/ensemble_ft_val.json
ship_ensemble runs/orient_local/best runs/orient_0ad_ft/best ft assets/models/orient/evaluation
# time to accuracy with the direction classifier (issue 12; the README's main command)
python experiments/time_to_accuracy.py --configs quick_direction --workdir runs/time_to_accuracy_direction \
  --out results/time_to_accuracy_quick_direction   # its Sweet Home 3D validation curve: --also-val's default
python -m upright_jax.eval --checkpoint runs/time_to_accuracy_direction/quick_direction --split test --json results/quick_direction_test.json
python -m upright_jax.eval --checkpoint runs/time_to_accuracy_direction/quick_direction --split test --rotations sphere --coarse none --json results/quick_direction_test_sphere.json
python experiments/eval_suite.py --checkpoint runs/time_to_accuracy_direction/quick_direction --on sh3d:val sh3d:test sh3d_partial:test flightgear:all \
  --rotations hemisphere --tta 1 --md results/quick_direction_real.md --json results/quick_direction_real.json
# the hemisphere agent retrained (issues 8 and 11): local features, 0 A.D., the warm start alone (53 min); its rule,
# committed before it trained: results/tilted_local_rule.md. The agent it replaces is scored before the export.
python -m upright_jax.train --config configs/orient_tilted_local.py --workdir runs/orient_tilted_local
VAL5="sh3d:val sh3d_partial:val procedural:val flightgear:val zeroad:val"
TESTH="sh3d:test sh3d_partial:test sh3d_single:test flightgear:all flightgear_partial:all procedural:test procedural_partial:test zeroad:test zeroad_partial:test"
python experiments/eval_suite.py --checkpoint runs/orient_tilted_local --on $VAL5 --rotations hemisphere --tta 1 \
  --md results/tilted_local_val.md --json results/tilted_local_val.json
python experiments/eval_suite.py --checkpoint assets/models/orient_tilted --on $VAL5 --rotations hemisphere --tta 1 \
  --md results/tilted_local_val_old.md --json results/tilted_local_val_old.json
python experiments/eval_suite.py --checkpoint assets/models/orient --on $VAL5 --rotations hemisphere --tta 1 --coarse axis_upper \
  --md results/tilted_local_val_classifier.md --json results/tilted_local_val_classifier.json
python experiments/eval_suite.py --checkpoint assets/models/orient_tilted --on $TESTH --rotations hemisphere --tta 1 \
  --md results/evaluation_orient_tilted_old_same.md --json results/evaluation_orient_tilted_old_same.json
python -c "from upright_jax.checkpoint import export_model; export_model('runs/orient_tilted_local/best', 'assets/models/orient_tilted')"
python -c "from upright_jax.config import save_json_atomic; save_json_atomic({'roughly_upright': 'orient', 'why_roughly_upright': 'see results/roughly_upright_ft_val.md, results/tilted_local_val.md, results/tilted_local_val_classifier.md'}, 'assets/models/orient/defaults.json')"
python experiments/eval_suite.py --checkpoint assets/models/orient_tilted --on $TESTH --rotations hemisphere --tta 1 4 \
  --md assets/models/orient_tilted/evaluation.md --json assets/models/orient_tilted/evaluation.json
# grasp determinism: two runs and one on a single worker give the same cases (compare the JSONs but for wall_s)
python experiments/grasp_place.py --quick --no-frames --no-progress --out /tmp/g1
python experiments/grasp_place.py --quick --no-frames --no-progress --out /tmp/g2
python experiments/grasp_place.py --quick --no-frames --no-progress --workers 1 --out /tmp/g3
python experiments/paper_recipe.py --replot results/paper_recipe.json   # the legend moved off the curves
python experiments/table1.py --source sh3d --scans partial --models agent -o model.local_scales=[0.08] --tag local   # issue 11's SH3D partial goal (26 min)
# 2026-12-17 late: an edge-convolution encoder (its rule first: results/edge_rule.md; it failed rule 1, so nothing more trained)
python experiments/ablate_orient.py --config configs/orient_local.py --reference runs/orient_local --stop 4000 --only edge_conv \
  --workdir runs/ablate_local --out ablation_local_edge
python experiments/bench_update.py --config configs/orient_local.py --variant "model.edge=[64]" --json results/bench_update_edge.json
# inputs whose up is an axis of their own frame: cube rotations, the classifier's answer kept to the six signed axes
python experiments/eval_suite.py --checkpoint assets/models/orient --rotations cube --coarse none input_axes --tta 1 \
  --on sh3d:val sh3d_partial:val flightgear:val flightgear_partial:val zeroad:val zeroad_partial:val procedural:val \
  --md results/axis_aligned_val.md --json results/axis_aligned_val.json
python experiments/eval_suite.py --checkpoint assets/models/orient --rotations cube --coarse none input_axes --tta 1 4 \
  --on sh3d:test sh3d_partial:test flightgear:all flightgear_partial:all procedural:test procedural_partial:test zeroad:test zeroad_partial:test \
  --md results/axis_aligned_test.md --json results/axis_aligned_test.json
python experiments/orient_files.py --rotations cube --axis-aligned --skip-speed --out results/orient_files_axis_aligned
python experiments/orient_files.py --rotations cube --skip-speed --out results/orient_files_cube
# the confidence calibrated (fitted on validation splits, FlightGear held out; writes assets/models/orient/calibration.json)
python experiments/calibrate_confidence.py --write --no-progress
python experiments/orient_files.py --skip-speed --out results/orient_files_calibrated   # p_correct through the tool
# Table 1's SH3D partial row with 512 points (its rule first: results/table1_sh3d_local512_rule.md)
# (train.time_limit_minutes=0: quick's 29-minute limit would stop it inside the warm start, as it did the first time)
python experiments/table1.py --source sh3d --scans partial --models agent -o 'model.local_scales=[0.08]' -o env.n_points=512 \
  -o train.time_limit_minutes=0 --tag local512
# 2026-12-17 evening: TTA for that row, chosen on validation first (results/table1_sh3d_local512_tta_rule.md; it failed, so no test run)
for k in 1 4; do python experiments/table1.py --source sh3d --scans partial --models agent -o 'model.local_scales=[0.08]' \
  -o env.n_points=512 --tag local512 --split val --tta $k; done
# 2026-12-17 late: the warm start alone for 8,000 updates (its rule first: results/table1_sh3d_local512long_rule.md; it failed)
python experiments/table1.py --source sh3d --scans partial --models agent -o 'model.local_scales=[0.08]' \
  -o env.n_points=512 -o train.time_limit_minutes=0 -o train.num_updates=8000 -o oracle.pretrain_updates=8000 \
  --tag local512long
# regularisation of the local classifier (its rules first: results/regularize_rule.md)
python experiments/ablate_orient.py --config configs/orient_local.py --reference runs/orient_local --stop 4000 \
  --only weight_decay strong_augment cutout --workdir runs/ablate_local --out ablation_local_regularize
python experiments/ablate_orient.py --config configs/orient_local.py --reference runs/orient_local --stop 4000 \
  --only dropout --workdir runs/ablate_local --out ablation_local_dropout   # the fourth candidate (the rule's amendment)
python experiments/ablate_orient.py --config configs/orient_local.py --reference runs/orient_local --stop 4000 \
  --only furniture_heavy --workdir runs/ablate_local --out ablation_local_mixture   # the fifth (the second amendment)
# the shipped model's generalisation gap: train, validation and test splits of each collection it trained on
python experiments/eval_suite.py --on sh3d:train sh3d:val sh3d:test zeroad:train zeroad:val zeroad:test \
  procedural:train procedural:val procedural:test flightgear:all --rotations sphere --tta 1 \
  --md results/generalization_gap.md --json results/generalization_gap.json
# a collection no model trained on: Sweet Home 3D's own default catalog (2026-12-17, late evening)
python experiments/near_duplicates.py data/sh3d_default.npz data/sh3d.npz \
  --files "$PKGS/sweethome3d/usr/share/sweethome3d/sweethome3d.jar" "$PKGS/sweethome3d-furniture" \
  --keep-unique data/sh3d_default.npz data/sh3d_default_unique.npz \
  --keep-unique data/sh3d_default_partial.npz data/sh3d_default_partial_unique.npz \
  --md results/near_duplicates_sh3d_default.md
python experiments/eval_suite.py --checkpoint assets/models/orient --on data/sh3d_default_unique.npz:all \
  data/sh3d_default_partial_unique.npz:all --rotations sphere --tta 1 \
  --json results/unseen_sh3d_default_unique_orient.json --md results/unseen_sh3d_default_unique_orient.md
python experiments/eval_suite.py --checkpoint assets/models/orient_tilted --on data/sh3d_default_unique.npz:all \
  data/sh3d_default_partial_unique.npz:all --rotations hemisphere --tta 1 \
  --json results/unseen_sh3d_default_unique_orient_tilted.json --md results/unseen_sh3d_default_unique_orient_tilted.md
python experiments/eval_suite.py --checkpoint assets/models/orient --on sh3d_default:all sh3d_default_partial:all \
  --rotations sphere hemisphere --tta 1 --baselines --per-category \
  --json results/unseen_sh3d_default_orient.json --md results/unseen_sh3d_default_orient.md
python experiments/eval_suite.py --checkpoint assets/models/orient_tilted --on sh3d_default:all sh3d_default_partial:all \
  --rotations hemisphere --tta 1 --baselines --per-category \
  --json results/unseen_sh3d_default_orient_tilted.json --md results/unseen_sh3d_default_orient_tilted.md
# the shipped classifier kept to the upper half (orient --roughly-upright) on the same catalog
python experiments/eval_suite.py --checkpoint assets/models/orient --on sh3d_default:all sh3d_default_partial:all \
  --rotations hemisphere --tta 1 --coarse axis_upper \
  --md results/unseen_sh3d_default_roughly_upright.md --json results/unseen_sh3d_default_roughly_upright.json
python experiments/ambiguity.py --on sh3d_default:all --out results/ambiguity_sh3d_default
python experiments/orient_files.py --collections sh3d_default --skip-speed --out results/orient_files_sh3d_default
# the tool's alternatives (its next answers) on the test splits' files (the default catalog's run above has them too)
python experiments/orient_files.py --out results/orient_files_alternatives
# files as they come (issue 31, point 5): the default mode takes a file's own frame as evidence; in stored frames turned
# between signed axes, and under uniform rotations (where it should change nothing), on the three file collections
python experiments/orient_files.py --rotations cube --collections sh3d flightgear sh3d_default --skip-speed --out results/orient_files_cube_default
python experiments/orient_files.py --rotations sphere --collections sh3d flightgear sh3d_default --skip-speed --out results/orient_files_sphere_default
python experiments/render_orient.py --alternatives --n 6
# is furniture validation limited by the number of training shapes? (its rule and amendments first: results/data_size_rule.md)
python -m upright_jax.data subset data/sh3d.npz --train-fraction 0.5 --out data/sh3d_half.npz
python -m upright_jax.data subset data/sh3d_partial.npz --train-fraction 0.5 --out data/sh3d_partial_half.npz
python experiments/ablate_orient.py --config configs/orient_local.py --reference runs/orient_local --stop 4000 \
  --only furniture_half --workdir runs/ablate_local --out ablation_local_data_size
python -m upright_jax.train --config configs/orient_local.py --workdir runs/ablate_local/furniture_half --resume --no-progress \
  -o "data.mixture=[{'source': 'procedural', 'scan': 'complete', 'weight': 1.0}, {'source': 'procedural', 'scan': 'partial', 'weight': 1.0}, {'source': 'sh3d_half', 'label': 'sh3d', 'weight': 1.5}, {'source': 'sh3d_partial_half', 'label': 'sh3d_partial', 'weight': 1.5}]"
python experiments/ablate_orient.py --config configs/orient_local.py --reference runs/orient_local --stop 20000 --start 16500 \
  --no-train --only furniture_half --workdir runs/ablate_local --out ablation_local_data_size_full
python experiments/ablate_orient.py --config configs/orient_local.py --reference runs/orient_local --stop 4000 \
  --only procedural_only --workdir runs/ablate_local --out ablation_local_no_furniture
# full settings (a GPU or a long run): the same commands without --quick; paper_recipe then trains 120 minutes
# issue 31: candidate ups (hull planes, principal axes, the classifier's modes) and a learned ranker, leave one collection out
# (the data/*.npz of the seven collections first; cand_proc: a procedural library only trained on)
python -m upright_jax.data build --source procedural --n-shapes 400 --n-points 2048 --quiet --out data/cand_proc.npz
python -m upright_jax.data build --source procedural --scan partial --n-shapes 400 --n-points 1024 --quiet --out data/cand_proc_partial.npz
python experiments/candidate_coverage.py --on data/cand_proc.npz data/cand_proc_partial.npz --max-shapes 300 --out runs/candidates/coverage_proc
python experiments/candidate_coverage.py --on sh3d sh3d_partial sh3d_default sh3d_default_partial flightgear flightgear_partial \
  zeroad zeroad_partial warzone warzone_partial megaglest megaglest_partial kicad kicad_partial --max-shapes 300 --out results/candidate_coverage
# what the ranker reads, timed a shape (the classifier's views, the candidates, their features)
python experiments/candidate_coverage.py --on sh3d --max-shapes 300 --speed 100 --out results/candidate_speed
# (the ranker reads the classifier over eight views and each candidate's profile; the hemisphere agent's look,
# --agent, is left out since 2026-12-21: the ranker did as well without it)
# (--save-ranker: also the shipped ranker, fitted on every collection's train split, and its calibration on
# the leave-one-out answers: assets/models/candidates, what `orient --ranker` runs)
python experiments/cross_collection.py --collections sh3d sh3d_default flightgear zeroad warzone megaglest kicad \
  --train-only cand_proc --n-estimators 200 --save-ranker assets/models/candidates --out results/cross_collection
# files as they come: the same, each stored frame turned among the signed axes (adds the axis choice's calibration)
python experiments/cross_collection.py --collections sh3d sh3d_default flightgear zeroad warzone megaglest kicad \
  --train-only cand_proc --n-estimators 200 --rotations cube --save-ranker assets/models/candidates \
  --out results/cross_collection_cube
# `orient --ranker` through the command line beside the default, on the same files, and its speed (quiet machine)
python experiments/orient_files.py --collections sh3d flightgear --ranker --speed-tta 4 --out results/orient_files_ranker
# the same ranker trained only on shapes the shipped classifier never saw (its features there are as on a new collection)
python experiments/cross_collection.py --collections sh3d sh3d_default flightgear zeroad warzone megaglest kicad \
  --train-only cand_proc --n-estimators 200 --train-on unseen-by-shipped --out results/cross_collection_unseen_by_shipped
# and trained on every shape of the other collections, all splits (2026-12-22: not adopted, see docs/history.md)
python experiments/cross_collection.py --collections sh3d sh3d_default flightgear zeroad warzone megaglest kicad \
  --train-only cand_proc --n-estimators 200 --train-on all --out results/cross_collection_train_all
# issue 31 (2026-12-21): the default classifier judged on the same seven collections: the shipped ensemble's
# members, its second member fine-tuned 3,000 more updates with and without composed scenes, and pairs of them
python -m upright_jax.train --config configs/orient_compose.py --workdir runs/orient_compose --no-progress
python -m upright_jax.train --config configs/orient_compose.py --workdir runs/orient_compose_ctrl -o augment.compose=0 \
  -o name=orient_compose_ctrl --no-progress   # = configs/orient_0ad_ft2.py but for the name
python -c "from upright_jax.checkpoint import export_model as e; e('runs/orient_compose/checkpoints', 'runs/orient_compose_final'); e('runs/orient_compose_ctrl/checkpoints', 'runs/orient_compose_ctrl_final')"
HELD="megaglest_unique:all sh3d_default:all flightgear:all warzone_unique:all kicad_unique:all megaglest_partial_unique:all sh3d_default_partial:all"
python experiments/ensemble_direction.py --members assets/models/orient#0 assets/models/orient#1 runs/orient_compose_final \
  --ensembles 0,1 0,2 --on $HELD sh3d:test zeroad:test procedural:test --rotations sphere \
  --md results/heldout_members_compose.md --json results/heldout_members_compose.json
python experiments/ensemble_direction.py --members assets/models/orient#0 assets/models/orient#1 --ensembles 0,1 \
  --on flightgear_partial:all warzone_partial_unique:all kicad_partial_unique:all sh3d_partial:test zeroad_partial:test \
  --rotations sphere --md results/heldout_members_partial.md --json results/heldout_members_partial.json
python experiments/ensemble_direction.py --members assets/models/orient#1 runs/orient_compose_final runs/orient_compose_ctrl_final \
  --ensembles 0,1 0,2 --on $HELD flightgear_partial:all warzone_partial_unique:all kicad_partial_unique:all sh3d:test \
  sh3d_partial:test zeroad:test zeroad_partial:test --rotations sphere --md results/heldout_pairs.md --json results/heldout_pairs.json
python experiments/yardstick.py results/heldout_members_compose.json results/heldout_members_partial.json \
  results/heldout_pairs.json --exclude procedural:test --note "(see results/yardstick_ship.md)" \
  --md results/yardstick_ship.md --json results/yardstick_ship.json
# the best single classifier against the default at the tool's TTA 4, by category, and through the command line
SETS="megaglest_unique:all sh3d_default:all flightgear:all warzone_unique:all kicad_unique:all sh3d:test zeroad:test"
python experiments/eval_suite.py --checkpoint assets/models/orient --on $SETS --rotations sphere --tta 4 --tta-resample \
  --per-category --md results/heldout_tta4_ensemble.md --json results/heldout_tta4_ensemble.json
python experiments/eval_suite.py --checkpoint runs/orient_compose_ctrl_final --on $SETS --rotations sphere --tta 4 --tta-resample \
  --per-category --md results/heldout_tta4_ft2.md --json results/heldout_tta4_ft2.json
python experiments/orient_files.py --checkpoint runs/orient_compose_ctrl_final --rotations sphere \
  --collections sh3d flightgear sh3d_default --skip-speed --out results/orient_files_sphere_ft2
# the agent with encode-once encoders (issue 33): Vector Neurons, a PointNet on the principal frame, the direction
# classifier's distribution; each on the procedural test split, then partial scans and real test splits
for c in quick_vn quick_frame quick_direction_agent quick_direction_agent512; do
  python -m upright_jax.train --config configs/$c.py --workdir runs/$c --no-progress
  python -m upright_jax.eval --checkpoint runs/$c --split test --json results/${c}_test.json
done
python -m upright_jax.eval --checkpoint runs/quick_direction_agent512 --split test --points 1024 \
  --json results/quick_direction_agent512_test_1024.json
# the main job's recipe (issue 33): its moves chosen on the validation split from the walks of a 512-point agent with
# ±4° and ±1° moves toward its classifier's mode; then the recipe, its walks on the test split and its real test splits
python -m upright_jax.train --config configs/quick_direction_agent512.py --workdir runs/qda512_fine --no-progress \
  -o "env.step_degrees=[4.0,1.0]" -o name=qda512_fine
python experiments/agent_ceiling.py --checkpoint 4and1=runs/qda512_fine --split val --walks 4 4,1 8,4,1 8,2 6,1 \
  --out results/agent_ceiling_walks
python -m upright_jax.train --config configs/quick_direction_agent_fine.py --workdir runs/quick_direction_agent_fine --no-progress
python -m upright_jax.eval --checkpoint runs/quick_direction_agent_fine --split test --json results/quick_direction_agent_fine_test.json
python experiments/agent_ceiling.py --checkpoint fine=runs/quick_direction_agent_fine --walks 4 --out results/agent_ceiling_fine
for c in quick_frame quick_direction_agent quick_direction_agent512 quick_direction_agent_fine; do
  python experiments/eval_suite.py --checkpoint runs/$c --on procedural:test procedural_partial:test sh3d:test flightgear:test \
    --rotations hemisphere sphere --json results/encode_once_suite_$c.json --md results/encode_once_suite_$c.md
done
# the direction agent on the shipped hemisphere agent's data (assets/models/orient_tilted), for the real test splits
python -m upright_jax.train --config configs/orient_tilted_direction.py --workdir runs/orient_tilted_direction --no-progress
python experiments/eval_suite.py --checkpoint runs/orient_tilted_direction --on procedural:test procedural_partial:test sh3d:test flightgear:test \
  --rotations hemisphere sphere --json results/encode_once_suite_orient_tilted_direction.json --md results/encode_once_suite_orient_tilted_direction.md
python -m upright_jax.train --config configs/orient_tilted_direction_fine.py --workdir runs/orient_tilted_direction_fine --no-progress
python experiments/eval_suite.py --checkpoint runs/orient_tilted_direction_fine --on procedural:test procedural_partial:test sh3d:test flightgear:test \
  --rotations hemisphere sphere --json results/encode_once_suite_orient_tilted_direction_fine.json --md results/encode_once_suite_orient_tilted_direction_fine.md
# where the direction agent loses its 5° points: its own classifier, or the 4° walk toward it; four variants of its
# recipe beside it (a finer grid with sharper targets; 512 points; 512 points at half the batch or half the width)
Q="python -m upright_jax.train --config configs/quick_direction_agent.py --no-progress"
$Q --workdir runs/probe33/g5t6 -o model.directions=5 -o direction.tau_deg=6
$Q --workdir runs/probe33/p512 -o env.n_points=512
$Q --workdir runs/probe33/p512b32 -o env.n_points=512 -o train.num_envs=32 -o oracle.pretrain_batch=256 \
  -o train.num_updates=1800 -o oracle.pretrain_updates=900 -o eval.every=300 -o checkpoint.every=300
$Q --workdir runs/probe33/p512w256 -o env.n_points=512 -o "model.encoder=[64, 128, 256]" -o train.num_updates=1600 \
  -o oracle.pretrain_updates=800 -o eval.every=400 -o checkpoint.every=400
R="reference=runs/quick_direction_agent grid602_tau6=runs/probe33/g5t6 points512=runs/probe33/p512 points512_batch32=runs/probe33/p512b32 points512_width256=runs/probe33/p512w256"
python experiments/agent_ceiling.py --checkpoint $R
python experiments/agent_ceiling.py --checkpoint $R --points 1024 --out results/agent_ceiling_1024
# a refine head on the modes the direction agent's heads read (model.refine_fc; its queries: the encoding's own
# mode where near the truth); refine_cap, its first draft, drew every query on the 15° cap around the truth.
# It did not help and was reverted: these two commands need the code of commit 9838214 (git checkout 9838214)
$Q --workdir runs/probe33/refine_mode -o "model.refine_fc=[256, 128]"
python experiments/agent_ceiling.py --checkpoint refine_mode=runs/probe33/refine_mode refine_cap=runs/probe33/refine_cap \
  --out results/agent_ceiling_refine
# the shipped model at the orient tool's TTA 4 with 1,024 points a copy instead of its 256 (issue 31)
python experiments/eval_suite.py --checkpoint assets/models/orient --on megaglest_unique:all sh3d_default:all flightgear:all \
  warzone_unique:all kicad_unique:all sh3d:test zeroad:test megaglest_partial_unique:all sh3d_default_partial:all \
  warzone_partial_unique:all --rotations sphere --tta 4 --tta-resample --points 256 1024 \
  --md results/points_heldout.md --json results/points_heldout.json
# the README's main job, timed from a fresh library cache (issue 30)
python experiments/main_job.py
# grasp-and-place with the Franka Panda arm (issue 34; about 8 minutes on 2 cores), and a second draw of
# the arbitrary poses (seed 1; about 5 minutes)
python experiments/grasp_arm.py --no-progress
python experiments/grasp_arm.py --no-progress --sets arbitrary --seed 1 --no-frames --out results/grasp_place_arm_seed1
# the README's tables and docs/results.md, from the result files above
python experiments/report.py
