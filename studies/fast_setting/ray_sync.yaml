# VDAC-mix learning per env step in one process and with 2 synchronous Ray rollout workers,
# heterogeneous_melee seeds 0-9, 60k env steps: writes ray_sync.csv / ray_sync_curves.csv.
#   ivrl_sweep studies/fast_setting/ray_sync.yaml --parallel 1
#   ivrl_report studies/fast_setting/ray_sync.csv --paired "vdac_mix[ray_2_sync]" vdac_mix --metric mean_win
name: ray_sync
algorithms: [vdac_mix]
scenarios:
  heterogeneous_melee: 60000
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
variants:
  default: []
  ray_2_sync: [ray_address=local, ray_workers=2, ray_sync=true]
overrides: [eval_every=10000, tensorboard=false]
reeval_episodes: 0
