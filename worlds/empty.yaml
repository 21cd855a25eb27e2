# No obstacles: a 4 m straight run (tests of odometry, goal detection and the node's stepping).
name: empty
robot: {model: burger, preset: paper, start: [0.0, 0.0, 0.0]}
goal: [4.0, 0.0]
# range_min 0.1 m: the VLP-16 driver's 0.9 m default would blind the memoryless grid to every
# obstacle nearer than ~0.9 m (docs/limitations.md, 'Simulated VLP-16 minimum range').
sensor: {type: vlp16, range_min: 0.1}
time_limit: 20.0
obstacles: []
