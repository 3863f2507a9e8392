# Non-combat UGV/UAV cooperation: UAVs scout (targets become known to the team once seen),
# UGVs drive to known targets and rescue them; batteries drain, the station recharges.
# battle_won = all targets rescued in time; enemies_killed = targets rescued.
episode_limit: 80
step_seconds: 0.5
physics_substeps: 2
world:
  width: 32.0
  height: 32.0
  obstacles:
    - [11.0, 6.0, 2.0, 6.0]
    - [11.0, 20.0, 2.0, 6.0]
    - [20.0, 13.0, 3.0, 6.0]
    - [25.0, 3.0, 4.0, 2.0]
    - [25.0, 27.0, 4.0, 2.0]
unit_types:
  rescue_ugv: {kind: ugv, health: 100.0, speed: 2.0, sight: 6.0, radius: 0.5, battery_drain: 0.01}
  scout_uav: {kind: uav, health: 40.0, speed: 4.0, sight: 7.0, radius: 0.4, battery_drain: 0.012}
team:
  - {type: rescue_ugv, count: 2}
  - {type: scout_uav, count: 2}
spawn: {team: [4.0, 16.0], spacing: 1.5, jitter: 0.3}
reward: {discover_bonus: 1.0, kill_bonus: 5.0, win_bonus: 10.0, max_reward: 20.0}
mission:
  n_targets: 4
  target_region: [14.0, 2.0, 30.0, 30.0]
  station: [3.0, 16.0]
  station_radius: 2.5
  charge_rate: 0.15
  rescue_radius: 1.0
  ugv_discover_range: 3.0
  start_battery: [0.6, 1.0]
