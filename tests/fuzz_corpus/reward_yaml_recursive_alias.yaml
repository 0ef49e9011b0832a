terms: &t
  loop: *t
