# ivdac_mix_fast with the innate reward in normalised units: each need category's utilities and
# the extrinsic reward divided by the running RMS of their own discounted return (reward_norm),
# the extrinsic weighed 5x as today, no further scale (the normalised innate reward of the
# project's scenarios is of the order of today's, between its early and its late size).
base: ivdac_mix_fast
reward_norm: true
reward_scale: 1.0
beta_extrinsic: 5.0
