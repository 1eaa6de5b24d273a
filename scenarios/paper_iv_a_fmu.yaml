# Section IV-A with both followers' plants replaced by the project's exported airframe FMU
# (fmus/quadrotor; "@quadrotor_fmi2.fmu" is built from the shipped sources on first use, or by
# `quadform fmu build`). Everything else is scenarios/paper_iv_a.yaml unchanged.
# kind: me -> the engine's RK4 integrates the FMU's states (same trajectories as the native
# plant to ~1e-9); kind: cs -> the FMU's own RK4 advances over each 1 ms communication step
# with the inputs held.
extends: paper_iv_a.yaml
description: "Section IV-A, follower plants as the exported quadrotor FMU (FMI 2, Model Exchange)"
subsystems:
  follower:
    blocks:
      plant:
        $replace:
          type: fmu
          params:
            path: "@quadrotor_fmi2.fmu"                # built by quadform (quadform fmu build)
            kind: me                                 # or cs
            port_map:
              inputs: {u: F, tau: [tau_1, tau_2, tau_3], d: [d_1, d_2, d_3], tau_d: [tau_d_1, tau_d_2, tau_d_3]}
              outputs: {p: [x, y, z], v: [vx, vy, vz], q: [phi, theta, psi], dq: [dphi, dtheta, dpsi]}
blocks:   # the FMU takes the airframe's parameters and initial position as FMU parameters
  f1: {params: {plant.p0: {$delete: true}, plant.parameters: {m: 4.34, Jx: 0.082, Jy: 0.0845, Jz: 0.1377, g: 9.8, x0: 15, y0: 5, z0: 0}}}
  f2: {params: {plant.p0: {$delete: true}, plant.parameters: {m: 4.34, Jx: 0.082, Jy: 0.0845, Jz: 0.1377, g: 9.8, x0: 15, y0: 0, z0: 0}}}
