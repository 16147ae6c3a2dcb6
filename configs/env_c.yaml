# Environment C (paper Fig. 6, right): two walls in a row with a walkable
# mesa between them; the goal is on the ground behind the second, taller
# wall, so the path needs at least two flights or one long one.
world:
  bounds: {min: [0, 0, 0], max: [20, 20, 8]}
  boxes:
    - {name: wall 1, center: [7.0, 10.0, 1.25], size: [1.0, 20.0, 2.5]}
    - {name: mesa, center: [10.0, 6.0, 0.5], size: [3.0, 6.0, 1.0], walkable: true}
    - {name: wall 2, center: [13.5, 10.0, 2.0], size: [1.0, 20.0, 4.0]}
    - {name: crate, center: [17.0, 12.0, 0.75], size: [2.0, 2.0, 1.5]}
start: {position: [2.0, 3.0, 0.0], mode: walk}
goal: {position: [18.0, 17.0, 0.0], mode: walk}
planner: {walk_nodes: 300, fly_nodes: 300, radius: 4.0, seed: 0}
