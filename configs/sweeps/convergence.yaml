# The paper's convergence study (section III-B): R x (N_w = N_f) x seeds on env A.
# 5 radii x 7 node counts x 10 seeds = 350 cells; docs/benchmarks.md gives its run time.
#   mmplan sweep configs/sweeps/convergence.yaml [--workers 2] [--scheduler tcp://HOST:PORT]
name: convergence
base: ../env_a.yaml
grid:
  planner.radius: [2, 3, 4, 5, 6]
  planner.walk_nodes: [50, 100, 200, 300, 500, 750, 1000]
tie:
  planner.fly_nodes: planner.walk_nodes
seeds: 10
