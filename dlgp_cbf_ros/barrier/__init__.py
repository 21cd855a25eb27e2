"""GP control barrier functions: the paper's DLGP-CBF and the GP-CBF baseline (no rclpy).

>>> from dlgp_cbf_ros.barrier import DLGPCBF
>>> cbf = DLGPCBF()
>>> status = cbf.fit([[1.0, 0.0]], [[0.0, 0.0]])
>>> round(cbf.evaluate([1.0, 0.0]).h, 3)
-0.1
"""

from dlgp_cbf_ros.barrier.base import BarrierStatus, BarrierValue, FitStatus
from dlgp_cbf_ros.barrier.dlgp_cbf import DLGPCBF
from dlgp_cbf_ros.barrier.gp_cbf import GPCBF

__all__ = ['BarrierStatus', 'BarrierValue', 'DLGPCBF', 'FitStatus', 'GPCBF']
