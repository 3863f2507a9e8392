# Fixed-character IVRL (reckless): needs weights fixed to the reckless preset of config/needs.yaml.
# why: the paper's characters, the innate reward alone, scaled as the default's: studies/baselines/
name: ivrl_reckless
learner: ivdac
mixer: qmix
needs: fixed
character: reckless
reward_scale: 0.2
beta_extrinsic: 0.0
entropy_anneal_steps: 0
