# Environment B (paper Fig. 6, middle): pillars on open ground and the goal
# on top of a tall platform that only flight can reach.
world:
  bounds: {min: [0, 0, 0], max: [20, 20, 8]}
  boxes:
    - {name: pillar 1, center: [6.0, 6.0, 2.5], size: [2.0, 2.0, 5.0]}
    - {name: pillar 2, center: [6.0, 14.0, 2.5], size: [2.0, 2.0, 5.0]}
    - {name: pillar 3, center: [11.0, 10.0, 2.5], size: [2.0, 4.0, 5.0]}
    - {name: step, center: [13.0, 3.5, 0.5], size: [3.0, 3.0, 1.0], walkable: true}
    - {name: tower, center: [16.0, 14.0, 1.5], size: [4.0, 4.0, 3.0], walkable: true}
start: {position: [2.0, 10.0, 0.0], mode: walk}
goal: {position: [16.0, 14.0, 3.0], mode: walk}
planner: {walk_nodes: 300, fly_nodes: 300, radius: 4.0, seed: 0}
