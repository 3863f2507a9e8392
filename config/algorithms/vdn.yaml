# VDN (Sunehag et al. 2018): QMIX's settings with the additive mixer Q_tot = sum_i Q_i.
# why: studies/baselines/
base: qmix
mixer: sum
