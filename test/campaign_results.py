"""Constructed campaign results (lines of runs.jsonl) for the campaign tests."""


def make_result(method, reached, collided, clearance, arrival, at_fault=None, unsafe=0.0,
                speed=None, world='w.yaml'):
    """Return one run's result; a collision with ``at_fault`` None has no contact record."""
    if not collided or at_fault is None:
        fault = dict.fromkeys(('at_fault_collision', 'not_at_fault_collision'),
                              None if collided else False)
    else:
        fault = {'at_fault_collision': at_fault, 'not_at_fault_collision': not at_fault,
                 'contact_obstacle': 'pole', 'contact_approach_speed_m_s': 0.4,
                 'contact_obstacle_speed_m_s': 0.0 if at_fault else 0.5}
    return {'job': {'world': world, 'method': method, 'seed': 0, 'out': ''},
            'metrics': {'reached_goal': reached, 'collided': collided, **fault,
                        'unsafe_belief_fraction': unsafe,
                        'max_speed_toward_obstacle_in_unsafe_set': speed,
                        'min_clearance_m': clearance, 'arrival_time_s': arrival}}


def crashed_result(method, world='w.yaml'):
    """Return the result of a run whose stack crashed (no metrics)."""
    return {'job': {'world': world, 'method': method, 'seed': 0, 'out': ''}, 'error': 'crashed'}
