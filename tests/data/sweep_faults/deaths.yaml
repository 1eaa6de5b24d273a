# Seven cases: case 2 calls os._exit(3), case 4 gets SIGSEGV, case 5 reads address 0 in C code
# (a real segmentation fault, as a crashing FMU); the others complete.
scenario: crash.yaml
name: deaths
grid:
  c.mode: [ok, ok, exit, ok, segv, deref, ok]
