# IVDAC-mix with the Coward character as the needs prior p (and the needs head's initial weights):
# the learned needs tilt around a safety-heavy prior (config/needs.yaml characters).
base: ivdac_mix
needs_init: coward
