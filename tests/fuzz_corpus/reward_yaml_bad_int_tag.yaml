terms:
  t: {type: action_cost, scale: !!int abc}
