# Rejected candidate (issue 8; cooperative_mission seeds 0-2: 0.510 / 0.810 / 0.520 against VDAC-mix's
# 0.815 / 0.620 / 0.875; heterogeneous_melee seeds 0-1: 1.000 / 0.880; docs/results/README.md).
# Issue 8 candidate: the default's mirror target around a prior tilted towards the categories
# whose advantage goes with the team's outcome: p · exp(rho_k / 0.25), rho_k the running
# correlation (rate 0.05 per update) of category k's standardised advantage with an extrinsic
# team critic's advantage, per robot kind. Extrinsic-anchored like the meta-gradient (LIIR /
# LIRPG), but closed-form and immediate, and bounded (rho in [-1, 1]: at most e^8 between two
# categories' prior weights), so the optimum stays interior.
# The needs network learns at the critic's rate (needs_lr_scale 1, the default's 0.1 lags the
# prior it tracks). Tuning, cooperative_mission seeds 3-4, 300k, 200-episode re-evaluations:
# 0.820 / 0.530 (median 0.675); at needs_lr_scale 0.1 0.605 / 0.710 (0.658); VDAC-mix 0.745.
base: ivdac_mix
needs_grad: mirror_team
needs_lr_scale: 1.0
needs_anchor_temperature: 0.25
needs_anchor_rate: 0.05
# Measured on the default of its day (extrinsic weight 1); pinned so that its tables resolve.
beta_extrinsic: 1.0
# measured before the default's entropy anneal (2026-12-19), and kept so
entropy_anneal_steps: 0
