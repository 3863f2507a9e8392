# IVDAC-mix, the default: a learned needs network, a QMIX-style mixer of the innate values.
# why: studies/needs/ (objective, extrinsic weight), studies/entropy_anneal/ (the anneal)
name: ivdac_mix
learner: ivdac
mixer: qmix
needs: learned
# the needs network fitted to the mirror-descent target p · exp(Â / λ): studies/needs/
needs_grad: mirror
needs_temperature: 1.0
needs_lr_scale: 0.1
needs_warmup_steps: 10000
# the innate reward is ~5x the extrinsic one; so the entropy bonus keeps its weight: studies/needs/
reward_scale: 0.2
# the extrinsic team reward (the win bonus) weighed alike with the innate one: studies/needs/
beta_extrinsic: 5.0
# both set for the project's utility units; an env with other units (--env): reward_norm: true
# with reward_scale: 1.0 weighs each category in units of its own return: studies/reward_units/
reward_norm: false
# the policy that trains late is the greedy one a deployment runs: studies/entropy_anneal/
entropy_anneal_steps: 250000
