# IVDAC-mix with the Reckless character as the needs prior p (and the needs head's initial
# weights): the learned needs tilt around a damage/kills-heavy prior with no safety weight.
base: ivdac_mix
needs_init: reckless
