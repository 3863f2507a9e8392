# SMAC 2s3z mirror: 3 melee UGVs + 2 ranged UAVs vs the same, scripted.
episode_limit: 80
step_seconds: 0.5
physics_substeps: 2
world:
  width: 32.0
  height: 32.0
  obstacles:            # UAVs fly over these; UGVs must go round and cannot see through them
    - [15.0, 3.0, 2.0, 7.0]
    - [15.0, 22.0, 2.0, 7.0]
unit_types:
  melee_ugv: {kind: ugv, health: 150.0, speed: 2.0, sight: 8.0, weapon: melee, weapon_range: 0.6, damage: 10.0, radius: 0.5}
  ranged_uav: {kind: uav, health: 100.0, speed: 3.0, sight: 11.0, weapon: ranged, weapon_range: 6.0, damage: 8.0, radius: 0.4}
team:
  - {type: melee_ugv, count: 3}
  - {type: ranged_uav, count: 2}
opponents:
  - {type: melee_ugv, count: 3}
  - {type: ranged_uav, count: 2}
spawn: {team: [9.0, 16.0], opponents: [23.0, 16.0], spacing: 1.5, opponent_spacing: 1.5, jitter: 0.5}
reward: {kill_bonus: 10.0, win_bonus: 200.0, max_reward: 20.0}
