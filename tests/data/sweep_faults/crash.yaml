# One user block (crashing_blocks:Crasher, this folder on PYTHONPATH) whose mode the sweeps vary.
name: crash
time: {stop: 0.05, step: 0.01}
blocks:
  c: {type: "crashing_blocks:Crasher"}
