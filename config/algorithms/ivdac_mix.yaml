# IVDAC-mix: learned needs network, monotonic QMIX-style mixer over the local innate values.
name: ivdac_mix
learner: ivdac
mixer: qmix
needs: learned
needs_dist: softmax
# The needs objective (issue 8, docs/results/README.md "Stable needs"): the needs network is fitted
# (KL) to the mirror-descent target w* ∝ p · exp(Â / λ), Â = per-category advantages standardised
# over live agent-steps, p = the needs_init prior (uniform = Neutral): a bounded tilt with an
# interior optimum that no category can win by its scale. It learns 10x slower than the critic,
# after a 10k-step critic warm-up. The paper-literal objective -(w . A_vec) is ivdac_mix_paper.
needs_grad: mirror
needs_temperature: 1.0
needs_lr_scale: 0.1
needs_warmup_steps: 10000
# The innate reward is in utility units (team utility = extrinsic share / unit 0.2), ~5x the
# extrinsic scale; rescale so the entropy bonus weighs as in VDAC (measured: without it the policy
# entropy collapsed and seed 0 plateaued at ~0.7 win rate; with it 0.9 at 30k env steps).
reward_scale: 0.2
# + the extrinsic team reward in the policy's reward (LIIR's proxy reward r_ex + λ r_in): the win
# bonus that the innate categories do not carry (measured: without it seed 0 of heterogeneous_melee
# oscillates between finished fights and time-limit draws, runs/needs eval.csv ep_len 55 vs 80).
# Weighted 5x (λ = 1/5): the innate reward is in utility units, ~5x the extrinsic scale, so this
# weighs the two alike (issue 8, 2026-12-17, docs/results/README.md "The extrinsic weight 5"):
# cooperative_mission 15 seeds mean 0.749 against 0.659 with weight 1 (VDAC-mix 0.691),
# close_quarters_swarm median 0.865 against 0.545 (seeds 0-2); melee and long range level. Over 15
# seeds on the current code the swarm's finals trail VDAC-mix's (mean 0.500 against 0.621) while
# its best evaluations lead (0.96 against 0.92): docs/results, "The criteria on the current code".
# The weight-1 default of the study is ivdac_mix_mirror_ext.
beta_extrinsic: 5.0
# The policy entropy bonus annealed linearly to 0 over 250k env steps (issue 8, 2026-12-19;
# docs/results/README.md "The anneal and the default paired on one machine"). On
# close_quarters_swarm the greedy policy froze where the sampled one won ('stop' repeated once the
# last enemies are out of sight); annealed, the policy that trains late is the one greedy runs:
# swarm 15 seeds +0.299 (95% +0.148 .. +0.454) paired against the unannealed default; mission 15
# seeds, all 30 runs on one machine, +0.012 (-0.086 .. +0.111); melee and long range hold. Set
# once (250k) before any run, not tuned. Without it: ivdac_mix_noanneal.
entropy_anneal_steps: 250000
