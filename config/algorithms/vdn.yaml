# VDN (Sunehag et al. 2018): QMIX's settings (qmix.yaml) with the additive mixer Q_tot = sum_i Q_i.
base: qmix
mixer: sum
