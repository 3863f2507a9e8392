# SMAC 5m_vs_6m mirror: 5 armoured ranged UGVs vs 6 scripted ranged UGVs (outnumbered).
# The team's extra armour (health 55 vs 45: ten hits to kill instead of eight) is what makes the
# fight winnable at all: with equal units the scripted focus-fire team wins ~2% (5 vs 6), with
# this armour ~60% (100 episodes), random play 0% (test_sim_solvable).
episode_limit: 70
step_seconds: 0.5
physics_substeps: 2
world:
  width: 32.0
  height: 32.0
  obstacles:            # (x, y, w, h): two pillars off the central lane
    - [14.0, 4.0, 4.0, 3.0]
    - [14.0, 25.0, 4.0, 3.0]
unit_types:
  armoured_ugv: {kind: ugv, health: 55.0, speed: 2.0, sight: 9.0, weapon: ranged, weapon_range: 5.0, damage: 6.0, radius: 0.5}
  ranged_ugv: {kind: ugv, health: 45.0, speed: 2.0, sight: 9.0, weapon: ranged, weapon_range: 5.0, damage: 6.0, radius: 0.5}
team:
  - {type: armoured_ugv, count: 5}
opponents:
  - {type: ranged_ugv, count: 6}
spawn: {team: [9.0, 16.0], opponents: [23.0, 16.0], spacing: 1.5, opponent_spacing: 1.5, jitter: 0.5}
reward: {kill_bonus: 10.0, win_bonus: 200.0, max_reward: 20.0}
