# Need categories, unit amounts and character presets (sim.needs.load_needs).
# Utility u_i,t[k] = raw_k / units[k]; raw quantities per agent per step:
#   team     : the team's extrinsic reward this step / n_agents (reward units, episode max 20)
#   safety   : own health change as a fraction of own max health (<= 0), minus death_penalty on
#              the step the robot dies (mission: dies = battery depleted)
#   damage   : damage this agent dealt, as a fraction of the victims' max health
#   kills    : enemies this agent killed (shared fractionally between co-attackers)
#   energy   : reduction of the battery drive D(b) = max(0, energy_reserve - b), fraction of
#              capacity (Keramati & Gutkin 2014): charging back towards the reserve > 0, draining
#              below it < 0, 0 above it; energy_reserve 1.0 = the plain battery change (the form
#              before 2026-12-17, which costs the team: studies/mission_gap "The energy need")
#   progress : this agent's task credit: 1 per target it discovered + 1 per target it rescued,
#              divided by the number of targets
profiles:
  combat:
    categories: [team, safety, damage, kills]
    units: {team: 0.2, safety: 0.1, damage: 0.1, kills: 1.0}
    death_penalty: 1.0
    characters:
      coward:   {team: 0.2, safety: 0.6, damage: 0.1, kills: 0.1}
      neutral:  {team: 0.25, safety: 0.25, damage: 0.25, kills: 0.25}
      reckless: {team: 0.2, safety: 0.0, damage: 0.4, kills: 0.4}
  mission:
    categories: [team, safety, energy, progress]
    units: {team: 0.2, safety: 0.1, energy: 0.05, progress: 0.25}
    death_penalty: 1.0
    energy_reserve: 0.3        # ~ the battery a robot needs to drive back to the station
    characters:
      coward:   {team: 0.2, safety: 0.4, energy: 0.3, progress: 0.1}
      neutral:  {team: 0.25, safety: 0.25, energy: 0.25, progress: 0.25}
      reckless: {team: 0.3, safety: 0.0, energy: 0.0, progress: 0.7}
scenarios:
  homogeneous_long_range: combat
  heterogeneous_melee: combat
  close_quarters_swarm: combat
  cooperative_mission: mission
  outnumbered_long_range: combat
  procedural_melee: combat
  procedural_long_range: combat
  procedural_mission: mission
