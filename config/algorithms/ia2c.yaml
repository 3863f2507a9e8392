# IA2C (the paper's IAL): independent actor-critics; each robot's critic V_i(o_i) sees only its
# own observation and learns the extrinsic team return (no mixer, no state). Optimiser, learning
# rate, targets and entropy bonus are the VDAC defaults, so the comparison changes only the critic.
name: ia2c
learner: ia2c
needs: none
