# The IVDAC-mix default with the extrinsic team reward weighted 5x in the policy's reward
# (r = w . u + 5 r_ex, LIIR's proxy reward r_ex + λ r_in with λ = 1/5): the innate reward is in
# utility units, ~5x the extrinsic scale, so this weighs the two alike. A candidate of the
# stable-needs study's mission follow-up (docs/results/README.md): rejected with the battery-change
# energy; with the drive-form energy (2026-12-17) the best mission candidate measured (15 seeds: mean
# 0.749 vs VDAC-mix 0.691; seeds 0-2 still short of the criterion), melee 1.000 on seeds 0-9, swarm
# median 0.865, long range 0.885; the demo and the characters not yet re-measured with it.
base: ivdac_mix
beta_extrinsic: 5.0
