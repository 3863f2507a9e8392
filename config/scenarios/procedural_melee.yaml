# Procedural heterogeneous combat (SMACv2-style; the candidate default scenario): each episode
# draws 4-6 opponents (melee UGVs / ranged UAVs), a reflect or surrounded start, its orientation
# and the opponents' stance (30%: they hold position) from its seed, so the team has to look
# before it acts. Team as in the 2s3z mirror.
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
opponents:              # the pool: at most this many of each type in an episode
  - {type: melee_ugv, count: 5}
  - {type: ranged_uav, count: 3}
procedural:
  layouts: {reflect: 0.5, surrounded: 0.5}
  rotate: true
  opponents: {count: [4, 6], types: {melee_ugv: 0.6, ranged_uav: 0.4}, hold: 0.3}
reward: {kill_bonus: 10.0, win_bonus: 200.0, max_reward: 20.0}
