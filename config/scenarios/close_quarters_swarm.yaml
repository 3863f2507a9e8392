# SMAC so_many_baneling mirror: 7 melee UGVs vs 32 kamikaze drones (splash damage on contact;
# a drone dies when it detonates). Engage slots = the 6 nearest visible drones per agent.
episode_limit: 60
step_seconds: 0.5
physics_substeps: 2
enemy_slots: 6
world:
  width: 32.0
  height: 32.0
  obstacles:
    - [14.0, 2.0, 3.0, 4.0]
    - [14.0, 26.0, 3.0, 4.0]
unit_types:
  melee_ugv: {kind: ugv, health: 120.0, speed: 2.0, sight: 8.0, weapon: melee, weapon_range: 1.0, damage: 12.0, radius: 0.5}
  kamikaze_uav: {kind: uav, health: 10.0, speed: 2.5, sight: 12.0, weapon: kamikaze, weapon_range: 0.1, damage: 40.0, splash_radius: 2.2, radius: 0.35}
team:
  - {type: melee_ugv, count: 7}
opponents:
  - {type: kamikaze_uav, count: 32}
spawn: {team: [8.0, 16.0], opponents: [26.0, 16.0], spacing: 1.1, opponent_columns: 4, opponent_spacing: 1.0, jitter: 0.3}
reward: {kill_bonus: 10.0, win_bonus: 200.0, max_reward: 20.0}
