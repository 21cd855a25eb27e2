# Parameters shared by every node of the stack (loaded first by the launcher).
/**:
  ros__parameters:
    use_sim_time: true
    # exact: lockstep simulation (pair messages by identical stamps); latest: real robot.
    sync_mode: exact
    # Virtual leading point distance L [m]: barrier and controller must agree. The paper does not
    # give L; 0.1 m keeps the point inside a Burger footprint (0.105 m) while keeping w = u/L tame.
    leading_point_distance: 0.1
