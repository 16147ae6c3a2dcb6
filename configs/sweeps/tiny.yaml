# A 4-cell sweep for tests and a quick look: two node counts x two seeds on env A.
name: tiny
base: ../env_a.yaml
grid:
  planner.walk_nodes: [100, 150]
tie:
  planner.fly_nodes: planner.walk_nodes
seeds: 2
