# The needs study's name for what became the IVDAC-mix default (mirror-descent needs target +
# extrinsic reward): kept so that the study's runs and tables (runs/needs*, docs/results) resolve.
base: ivdac_mix
