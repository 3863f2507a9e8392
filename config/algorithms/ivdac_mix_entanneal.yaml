# The default with the policy entropy bonus annealed linearly to 0 over 250k env steps (issue 8
# study, 2026-12-17). Why: on close_quarters_swarm the greedy evaluation loses where the sampled
# policy wins (15 seeds: training win rate 0.71, greedy final 0.50; VDAC-mix 0.87 / 0.62), and
# in the greedy episodes it loses the robots pick 'stop' and stand still once the last enemies
# are out of sight (the observation stops changing, so the argmax repeats): 65-96% of their
# actions over the last 20 steps. Late in training the policy should be the one greedy runs.
base: ivdac_mix
entropy_anneal_steps: 250000
