# One static cylinder 0.3 m left of the straight 5 m path: the robot must swerve.
name: one_static
robot: {model: burger, preset: paper, start: [0.0, 0.0, 0.0]}
goal: [5.0, 0.0]
# range_min 0.1 m: the VLP-16 driver's 0.9 m default would blind the memoryless grid to every
# obstacle nearer than ~0.9 m (docs/limitations.md, 'Simulated VLP-16 minimum range').
sensor: {type: vlp16, range_min: 0.1}
time_limit: 25.0
obstacles:
  - {name: static_1, shape: cylinder, radius: 0.4, position: [2.5, 0.3]}
