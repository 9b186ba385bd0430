# A plant of your own: env=custom env._target_=my_module.MyPlant, its keys appended with
# +env.KEY=VALUE (or write conf/env/NAME.yaml beside your module; docs/plants.md).
_target_: ???
# An ODEPlant that gives no penalty_reward gets one derived from its reward: failing no better
# than the region's worst state (docs/plants.md, penalty_reward).
