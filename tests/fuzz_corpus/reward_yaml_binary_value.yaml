terms:
  t: {type: action_cost, scale: !!binary AAAA}
