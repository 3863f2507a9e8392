# Procedural homogeneous ranged combat (SMACv2-style): 4 ranged UGVs against 3-6 of the same,
# with a reflect or surrounded start, its orientation and the opponents' stance (half the
# episodes they hold position: standing and shooting no longer wins) drawn from each seed.
episode_limit: 60
step_seconds: 0.5
physics_substeps: 2
world:
  width: 32.0
  height: 32.0
  obstacles:            # (x, y, w, h): two pillars off the central lane
    - [14.0, 4.0, 4.0, 3.0]
    - [14.0, 25.0, 4.0, 3.0]
unit_types:
  ranged_ugv: {kind: ugv, health: 45.0, speed: 2.0, sight: 9.0, weapon: ranged, weapon_range: 5.0, damage: 6.0, radius: 0.5}
team:
  - {type: ranged_ugv, count: 4}
opponents:              # the pool: at most this many in an episode
  - {type: ranged_ugv, count: 6}
procedural:
  layouts: {reflect: 0.5, surrounded: 0.5}
  rotate: true
  opponents: {count: [3, 6], types: {ranged_ugv: 1.0}, hold: 0.5}
reward: {kill_bonus: 10.0, win_bonus: 200.0, max_reward: 20.0}
