# Fixed-character IVRL (neutral): needs weights fixed to the neutral preset of config/needs.yaml.
# why: the paper's characters, the innate reward alone, scaled as the default's: studies/baselines/
name: ivrl_neutral
learner: ivdac
mixer: qmix
needs: fixed
character: neutral
reward_scale: 0.2
beta_extrinsic: 0.0
entropy_anneal_steps: 0
