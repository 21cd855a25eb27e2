# The paper's experiment (Sec. V-A): a TurtleBot3 with a VLP-16 drives from (-8, 3) to (10, -2)
# among black static circles and coloured dynamic circles of different speeds crossing the straight
# path. The paper gives no obstacle positions or speeds; this layout follows one written rule (see
# docs/simulator.md) and was not tuned to any method's results:
#   - the path is the straight segment start -> goal (18.68 m, direction u, left normal n);
#   - static circles sit on the path or up to 0.9 m beside it, at 15-92 % of its length;
#   - each dynamic circle crosses the path at a point, timed so that a robot driving straight at
#     the nominal 0.65 m/s would reach that point at the same moment (a collision course).
name: paper
robot: {model: burger, preset: paper, start: [-8.0, 3.0, -0.2709]}   # yaw toward the goal
goal: [10.0, -2.0]
goal_tolerance: 0.2
# range_min 0.1 m: the VLP-16 driver's 0.9 m default would blind the memoryless grid to every
# obstacle nearer than ~0.9 m (docs/limitations.md, 'Simulated VLP-16 minimum range').
sensor: {type: vlp16, horizontal_resolution_deg: 0.2, rate_hz: 10.0, noise_std: 0.008,
         range_min: 0.1}
time_limit: 90.0
obstacles:
  # static (black): path fractions 0.15, 0.40 (+0.7 n), 0.57 (-0.8 n), 0.74, 0.92 (+0.9 n)
  - {name: static_1, shape: cylinder, radius: 0.40, position: [-5.30, 2.25]}
  - {name: static_2, shape: cylinder, radius: 0.50, position: [-0.61, 1.67]}
  - {name: static_3, shape: cylinder, radius: 0.35, position: [2.05, -0.62]}
  - {name: static_4, shape: cylinder, radius: 0.45, position: [5.32, -0.70]}
  - {name: static_5, shape: cylinder, radius: 0.30, position: [8.80, -0.73]}
  # dynamic (coloured)
  # 0.30 m/s along -n, constant velocity; meets the path at (-2.60, 1.50) at t = 8.6 s
  - {name: dynamic_slow, shape: cylinder, radius: 0.30, position: [-1.91, 3.99],
     velocity: [-0.080, -0.289]}
  # 0.50 m/s back and forth along n rotated +30 deg, crossing (1.00, 0.50) at t = 5, 15, 25 s
  - {name: dynamic_medium, shape: cylinder, radius: 0.30, waypoints: [[1.62, -1.92], [0.38, 2.92]],
     speed: 0.5, loop: true}
  # 0.70 m/s back and forth along n rotated -20 deg, crossing (3.70, -0.25) at t = 6.2, 18.7 s
  - {name: dynamic_fast, shape: cylinder, radius: 0.30, waypoints: [[1.17, -3.80], [6.23, 3.30]],
     speed: 0.7, loop: true}
  # 0.40 m/s back and forth along n, crossing (6.76, -1.10) at t = 7.9, 23.6 s
  - {name: dynamic_late, shape: cylinder, radius: 0.30, waypoints: [[5.92, -4.13], [7.60, 1.93]],
     speed: 0.4, loop: true}
