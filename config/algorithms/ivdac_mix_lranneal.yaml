# IVDAC-mix with the needs network's learning rate annealed linearly to 0 over 100k env steps
# (needs_lr_anneal_steps). RMSprop is invariant to the needs-loss scale (needs_coef=0.1 changed
# nothing), so the needs network is slowed through its own learning rate; after 100k the team
# reward is a fixed (observation-dependent) function and stops moving under the policy.
name: ivdac_mix_lranneal
learner: ivdac
mixer: qmix
needs: learned
needs_dist: softmax
needs_grad: advantage
reward_scale: 0.2
needs_lr_anneal_steps: 100000
