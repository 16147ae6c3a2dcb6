# Environment A (paper Fig. 6, left; the one the paper simulates).
# A wall spans the whole field, so no walk gets past it: the robot walks to
# it, flies over, lands, walks on around a block, and flies once more up onto
# the goal platform.  Units: metres; the ground is the plane z = 0.
world:
  bounds: {min: [0, 0, 0], max: [20, 20, 8]}
  boxes:
    - {name: wall, center: [5.5, 10.0, 1.0], size: [1.0, 20.0, 2.0]}
    - {name: block, center: [11.0, 10.0, 1.5], size: [2.0, 4.0, 3.0]}
    - {name: goal platform, center: [17.0, 17.0, 0.5], size: [4.0, 4.0, 1.0], walkable: true}
start: {position: [2.0, 2.0, 0.0], mode: walk}
goal: {position: [17.0, 17.0, 1.0], mode: walk}
planner: {walk_nodes: 300, fly_nodes: 300, radius: 4.0, seed: 0}
