terms:
  task: {type: env_reward}
  task: {type: action_cost, scale: 9}
