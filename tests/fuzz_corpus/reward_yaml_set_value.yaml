terms:
  t: {type: action_cost, scale: !!set {a, b}}
