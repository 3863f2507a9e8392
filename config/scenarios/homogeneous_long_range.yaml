# SMAC 3m mirror: 3 ranged UGVs vs 3 scripted ranged UGVs (symmetric; focus fire wins).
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
  - {type: ranged_ugv, count: 3}
opponents:
  - {type: ranged_ugv, count: 3}
spawn: {team: [9.0, 16.0], opponents: [23.0, 16.0], spacing: 1.5, opponent_spacing: 1.5, jitter: 0.5}
reward: {kill_bonus: 10.0, win_bonus: 200.0, max_reward: 20.0}
