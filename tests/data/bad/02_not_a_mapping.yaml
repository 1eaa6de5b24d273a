# expect: 2: a scenario must be a mapping
- just
- a list
