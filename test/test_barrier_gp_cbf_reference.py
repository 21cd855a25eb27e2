"""GP-CBF equals the authors' published implementation on fixed LiDAR data sets.

Provenance of the expected numbers: the authors' repository (Keyumarsi et al., RA-L 2024, MIT),
``lidar_gp_cbf/control_lib/GP_h.py`` at commit 8eb0c3c7bf204b5238d1742ec9b3c5ed7a9348f3, class
``GP`` with their scenario's hyperparameters ``hypers_gp = [l, sigma_f, sigma_y] = [0.17, 1,
1e-2]``, ``min_d_sample = 0.05``, ``dh_dt = 0.4``: a fresh ``GP`` per query, ``new_iter()``, every
return passed to ``set_new_data`` in the order below (their greedy 0.05 m filter), then
``get_cbf_safety_prediction([[x, y]])``; h is its third output, grad h is minus its first.
Their one defect was undone for the run: ``value_eye_fill`` adds sigma_y^2 to every "diagonal"
of a kernel matrix, including the (1, N) cross covariance k(q, X) (entry k(q, X_0)); it was made
to add it to the square K(X, X) only. They also add a 1e-10 jitter to K, which is why the match
is 1e-7, not machine precision. Only the numbers are kept here, none of their code.

Their noise enters as sigma_y^2 = 1e-4; ``GPCBF(noise=1e-2)`` (the value this project used
before) differs from these numbers by up to 0.23 in h and 1.5 in grad h.
"""

import numpy as np
import pytest

from dlgp_cbf_ros.barrier import GPCBF
from dlgp_cbf_ros.barrier.configured import load_barrier_config, make_barrier
from dlgp_cbf_ros.barrier.sampling import gp_cbf_samples

REFERENCE = {
    'arc': {
        'returns': [
            (0.6978, 0.341), (0.6997, 0.289), (0.6532, 0.2837), (0.6397, 0.2503), (0.6149, 0.223),
            (0.6096, 0.1869), (0.5902, 0.1546), (0.6003, 0.1175), (0.6046, 0.0828), (0.6, 0.0471),
            (0.6093, 0.013), (0.6272, -0.0177), (0.6419, -0.049), (0.6547, -0.0826),
            (0.6777, -0.1097), (0.7097, -0.1268),
        ],
        'expected': [  # (query, h, grad h)
            ((0.0, 0.0), 0.8944635148941188, (-0.11144768635464557, -0.009890382653028187)),
            ((0.35, 0.05), 0.12267217767881419, (-6.0327558521872575, -0.81388497181427)),
            ((0.5, 0.3), -0.4984512315192048, (-5.673331413838177, 3.6170123371021883)),
            ((0.45, -0.2), 0.25980443884494886, (-4.4475186484020535, -3.6789399968774763)),
            ((-0.3, 0.4), 0.8999988580825258, (-3.5188291626335835e-05, 7.770450564683358e-06)),
        ],
    },
    'wall': {
        'returns': [
            (0.55, -0.45), (0.55, -0.375), (0.55, -0.3), (0.55, -0.225), (0.55, -0.15),
            (0.55, -0.075), (0.55, -0.0), (0.55, 0.075), (0.55, 0.15), (0.55, 0.225), (0.55, 0.3),
            (0.55, 0.375), (0.55, 0.45),
        ],
        'expected': [  # (query, h, grad h)
            ((0.0, 0.0), 0.8893275049788377, (-0.20310976683872942, -2.4111124600739185e-17)),
            ((0.3, 0.1), 0.22197959618680382, (-5.865228406688552, 0.0014167310913704237)),
            ((0.45, -0.3), -0.7807929102298207, (-5.8158924229405535, -0.024608754940948843)),
            ((0.2, 0.6), 0.7059367777847251, (-2.350246635825128, 0.6247530601043392)),
            ((0.4, 0.0), -0.4555472557762964, (-7.03571240022299, -3.864330592357317e-15)),
        ],
    },
    'gap': {
        'returns': [
            (0.4, 0.6232), (0.3468, 0.5786), (0.3121, 0.5184), (0.3, 0.45), (0.3121, 0.3816),
            (0.3468, 0.3214), (0.4, 0.2768), (0.4, -0.2768), (0.3468, -0.3214), (0.3121, -0.3816),
            (0.3, -0.45), (0.3121, -0.5184), (0.3468, -0.5786), (0.4, -0.6232),
        ],
        'expected': [  # (query, h, grad h)
            ((0.0, 0.0), 0.8723909984383933, (-0.3871126395377277, -6.6689074009027616e-15)),
            ((0.25, 0.0), 0.4182306156993668, (-3.681396891492551, 8.38773571885302e-14)),
            ((0.4, 0.1), -0.3105839181241804, (-2.193486315895707, -3.9558970225417256)),
            ((0.2, 0.35), -0.32259391179331975, (-6.7493072170373605, -2.4795457298920263)),
            ((0.1, -0.5), 0.2276787739246807, (-5.500164295416284, -0.7910344902959056)),
        ],
    },
}


def published_fit(returns, barrier):
    """Select the samples as the authors do (robot at the origin, 1 m, 0.05 m) and fit."""
    barrier.fit(gp_cbf_samples(np.array(returns), [0.0, 0.0], 1.0, 0.05))
    return barrier


@pytest.mark.parametrize('scene', sorted(REFERENCE))
def test_default_gp_cbf_equals_the_published_code(scene):
    cbf = published_fit(REFERENCE[scene]['returns'], GPCBF())
    for query, h, grad in REFERENCE[scene]['expected']:
        value = cbf.evaluate(query)
        assert value.h == pytest.approx(h, abs=1e-6)
        np.testing.assert_allclose(value.grad, grad, atol=2e-6)


def test_packaged_gp_cbf_configuration_is_the_published_barrier():
    cbf = published_fit(REFERENCE['arc']['returns'],
                        make_barrier(load_barrier_config('gp_cbf')))
    query, h, _ = REFERENCE['arc']['expected'][1]
    assert cbf.evaluate(query).h == pytest.approx(h, abs=1e-6)


def test_the_former_noise_of_1e2_is_a_different_barrier():
    cbf = published_fit(REFERENCE['arc']['returns'], GPCBF(noise=1e-2))
    errors = [abs(cbf.evaluate(query).h - h) for query, h, _ in REFERENCE['arc']['expected']]
    assert max(errors) > 0.1
