# Fig. 8 of the paper through `skein sweep`: the formation RMSE over k for the shadowing
# σ_sh ∈ {0.5, …, 5.5} dB (ranging) and the AOA deviation σ0_b ∈ {5, 10, 20, 30}° (bearing),
# in LOS and NLOS, with the paper's estimation model and control law and no actuation noise
# (as `skein reproduce --only fig8`, which prints the same numbers).
version: 1
name: fig8
trials: 100
set:
  control.policy: paper
  control.actuation_noise_m: 0
  simulation.estimator: paper
grids:
  - sensing.model: [ranging]
    sensing.ranging.sigma_sh_db: [0.5, 1.5, 2.5, 3.5, 4.5, 5.5]
    scenario: [../paper-formation-los.yaml, ../paper-formation-nlos.yaml]
  - sensing.model: [bearing]
    sensing.bearing.sigma_deg: [5, 10, 20, 30]
    scenario: [../paper-formation-los.yaml, ../paper-formation-nlos.yaml]
