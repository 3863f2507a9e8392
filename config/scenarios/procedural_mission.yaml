# Procedural cooperative mission: the cooperative_mission rules (UAVs scout, UGVs rescue, batteries,
# a charging station) on a world drawn per episode from its seed: the station (the team starts on
# it), 3-5 obstacles, the targets and the orientation (a multiple of 90 degrees).
episode_limit: 80
step_seconds: 0.5
physics_substeps: 2
world:
  width: 32.0
  height: 32.0
  obstacles: []         # drawn per episode (procedural.obstacles)
unit_types:
  rescue_ugv: {kind: ugv, health: 100.0, speed: 2.0, sight: 6.0, radius: 0.5, battery_drain: 0.01}
  scout_uav: {kind: uav, health: 40.0, speed: 4.0, sight: 7.0, radius: 0.4, battery_drain: 0.012}
team:
  - {type: rescue_ugv, count: 2}
  - {type: scout_uav, count: 2}
spawn: {spacing: 1.5, jitter: 0.2, team_columns: 2}   # a 2 x 2 block on the station
reward: {discover_bonus: 1.0, kill_bonus: 5.0, win_bonus: 10.0, max_reward: 20.0}
mission:
  n_targets: 4
  target_region: [14.0, 2.0, 30.0, 30.0]
  station_radius: 2.5
  charge_rate: 0.15
  rescue_radius: 1.0
  ugv_discover_range: 3.0
  start_battery: [0.6, 1.0]
procedural:
  rotate: true
  station_region: [3.0, 5.0, 6.0, 27.0]
  obstacles: {count: [3, 5], width: [1.5, 3.0], height: [3.0, 6.0], region: [9.0, 2.0, 29.0, 30.0], gap: 2.0}
