terms:
  t: {type: env_reward}
  t: {type: action_cost}
