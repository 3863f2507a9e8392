# Issue 8 candidate: the default's mirror target around a prior tilted towards the categories
# whose advantage goes with the team's outcome: p · exp(rho_k / 0.25), rho_k the running
# correlation (rate 0.05 per update) of category k's standardised advantage with an extrinsic
# team critic's advantage, per robot kind. Extrinsic-anchored like the meta-gradient (LIIR /
# LIRPG), but closed-form and immediate, and bounded (rho in [-1, 1]: at most e^8 between two
# categories' prior weights), so the optimum stays interior.
base: ivdac_mix
needs_grad: mirror_team
needs_anchor_temperature: 0.25
needs_anchor_rate: 0.05
