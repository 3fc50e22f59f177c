# Seed 001 table 9.1 as a study: the simulation's comparison of the two gain methods, over
# perturbations of the plant's masses and inertias (0-50 %) and 10 seeds each. As the seed's
# simulation (section 9.3): no friction in the plant, no friction compensation, ideal sensing;
# the figure is the tool's largest deviation along X during the reference move (m).
#   umis sweep sweeps/table_9_1.yaml            # 120 runs, in process, on every core
name: table_9_1
move: reference
fixed:
  law: computed_torque
  friction: false
  friction_compensation: none
  ideal_sensing: true
grid:
  gains: [hand_tuned, response_time]
  perturbation_percent: [0, 10, 20, 30, 40, 50]
  perturbation_seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
