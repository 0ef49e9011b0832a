terms:
  t: {type: action_cost, scale: 2020-01-01}
