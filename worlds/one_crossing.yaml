# One cylinder crossing the straight 5 m path at 0.5 m/s; it reaches the path at x = 2.5 at t = 5 s,
# when a robot at the nominal 0.65 m/s (0.5 s to accelerate) is about 0.3 m short of that point.
name: one_crossing
robot: {model: burger, preset: paper, start: [0.0, 0.0, 0.0]}
goal: [5.0, 0.0]
# range_min 0.1 m: the VLP-16 driver's 0.9 m default would blind the memoryless grid to every
# obstacle nearer than ~0.9 m (docs/limitations.md, 'Simulated VLP-16 minimum range').
sensor: {type: vlp16, range_min: 0.1}
time_limit: 25.0
obstacles:
  - {name: crossing_1, shape: cylinder, radius: 0.3, position: [2.5, 2.5], velocity: [0.0, -0.5]}
