"""``PointCloud2`` with named scalar fields: :func:`make_cloud` packs, :func:`read_cloud` unpacks.

:func:`read_cloud` checks the layout and size of an incoming cloud and raises
:class:`~dlgp_cbf_ros.nodes.input_checks.InputRejected` on a malformed one.
"""

import sys

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField

from dlgp_cbf_ros.nodes.input_checks import InputRejected, MAX_CLOUD_POINTS

_NP_TO_POINTFIELD = {
    np.dtype(np.float32): PointField.FLOAT32,
    np.dtype(np.float64): PointField.FLOAT64,
    np.dtype(np.int32): PointField.INT32,
    np.dtype(np.uint32): PointField.UINT32,
    np.dtype(np.uint16): PointField.UINT16,
    np.dtype(np.uint8): PointField.UINT8,
}
_POINTFIELD_TO_NP = {code: dtype for dtype, code in _NP_TO_POINTFIELD.items()}


def make_cloud(header, columns, dtype=np.float32):
    """Pack equal-length 1-D columns into an unorganised ``PointCloud2`` (height 1).

    Parameters
    ----------
    header : std_msgs.msg.Header
        Stamp and frame of the cloud.
    columns : dict of str to array_like
        Field name to values, in field order; all of length ``n``. A value that is already a
        numpy array of a supported dtype keeps that dtype, others are cast to ``dtype``.
    dtype : numpy dtype
        Default dtype for columns given as lists.

    Returns
    -------
    sensor_msgs.msg.PointCloud2
    """
    arrays = {}
    for name, values in columns.items():
        array = np.asarray(values)
        if array.dtype not in _NP_TO_POINTFIELD:
            array = array.astype(dtype)
        arrays[name] = array.reshape(-1)
    lengths = {len(a) for a in arrays.values()}
    if len(lengths) > 1:
        raise ValueError(f'cloud columns differ in length: {sorted(lengths)}')
    count = lengths.pop() if lengths else 0
    record = np.dtype([(name, array.dtype) for name, array in arrays.items()])
    packed = np.empty(count, dtype=record)
    for name, array in arrays.items():
        packed[name] = array
    msg = PointCloud2()
    msg.header = header
    msg.height = 1
    msg.width = count
    msg.fields = [PointField(name=name, offset=record.fields[name][1],
                             datatype=_NP_TO_POINTFIELD[array.dtype], count=1)
                  for name, array in arrays.items()]
    msg.is_bigendian = sys.byteorder != 'little'
    msg.point_step = record.itemsize
    msg.row_step = record.itemsize * count
    msg.is_dense = True
    msg.data = packed.tobytes()
    return msg


def read_cloud(msg, required=(), max_points=MAX_CLOUD_POINTS):
    """Unpack a ``PointCloud2`` into a dict of 1-D numpy arrays, one per field.

    Big-endian clouds (``is_bigendian``) are decoded; rows must not be padded
    (``row_step == width * point_step``).

    Raises
    ------
    InputRejected
        ``missing_fields`` if a field in ``required`` is missing; ``too_large`` beyond
        ``max_points`` points; ``bad_layout`` if a field is unsupported (type, count > 1, a
        repeated name) or does not fit in ``point_step``, or ``row_step`` or the data length does
        not match ``width``, ``height`` and ``point_step``.
    """
    names = [f.name for f in msg.fields]
    if len(set(names)) != len(names):
        raise InputRejected('bad_layout', f'PointCloud2 repeats a field name: {names}')
    missing = [name for name in required if name not in names]
    if missing:
        raise InputRejected('missing_fields', f'PointCloud2 lacks fields {missing} (has '
                            f'{names})')
    count = msg.width * msg.height
    if count > max_points:
        raise InputRejected('too_large', f'PointCloud2 has {count} points, more than '
                            f'{max_points}')
    formats, offsets = [], []
    for field in msg.fields:
        if field.datatype not in _POINTFIELD_TO_NP or field.count != 1:
            raise InputRejected('bad_layout', f'unsupported PointCloud2 field {field.name!r} '
                                f'(datatype {field.datatype}, count {field.count})')
        dtype = _POINTFIELD_TO_NP[field.datatype]
        if field.offset + dtype.itemsize > msg.point_step:
            raise InputRejected('bad_layout', f'PointCloud2 field {field.name!r} at offset '
                                f'{field.offset} does not fit in point_step {msg.point_step}')
        formats.append(dtype.newbyteorder('>' if msg.is_bigendian else '<'))
        offsets.append(field.offset)
    if msg.height > 0 and msg.row_step != msg.width * msg.point_step:
        raise InputRejected('bad_layout', f'PointCloud2 row_step {msg.row_step} is not width '
                            f'{msg.width} x point_step {msg.point_step}')
    if len(msg.data) != count * msg.point_step:
        raise InputRejected('bad_layout', f'PointCloud2 data has {len(msg.data)} bytes, '
                            f'expected {count * msg.point_step}')
    record = np.dtype({'names': names, 'formats': formats, 'offsets': offsets,
                       'itemsize': msg.point_step})
    packed = np.frombuffer(bytes(msg.data), dtype=record, count=count)
    return {name: packed[name].astype(packed[name].dtype.newbyteorder('='))
            for name in names}
