# Environment D (issue 14): friction decides the route.  A strip of ice (mu_c 0.1, too slippery for
# any trot: simulation.walk.friction_gait starts at 0.17) crosses the field between start and goal,
# except at its north end, where the floor is only wet (mu_c 0.2: the RG-limited trot there is the
# full 0.3 m/s, turning at up to 0.3 rad/s).  Without the patches the cheapest plan walks straight
# across; with them it walks north around the ice and over the wet floor (flying over the ice costs
# some 1,400 J more).  Units: metres; the ground is the plane z = 0.
world:
  bounds: {min: [0, 0, 0], max: [20, 20, 8]}
  ground: {friction: {static: 0.6, kinetic: 0.54}}
  patches:
    - {name: ice, min: [9.0, 0.0], max: [11.0, 14.0], friction: {static: 0.12, kinetic: 0.1}}
    - {name: wet floor, min: [9.0, 14.0], max: [11.0, 20.0], friction: {static: 0.25, kinetic: 0.2}}
start: {position: [2.0, 10.0, 0.0], mode: walk}
goal: {position: [18.0, 10.0, 0.0], mode: walk}
planner: {walk_nodes: 300, fly_nodes: 300, radius: 4.0, seed: 0}
