terms:
  7: {type: env_reward}
