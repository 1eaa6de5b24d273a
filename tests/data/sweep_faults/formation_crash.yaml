# The sweep tests' tiny formation with a Crasher block beside it (its draws load a real scenario).
extends: ../sweep/tiny_formation.yaml
name: formation_crash
blocks:
  c: {type: "crashing_blocks:Crasher"}
