"""hawt_bag: rosbag2 (Jazzy) compatible MCAP bags and CDR codecs, without rclpy.

One module per responsibility, as in ternaris/rosbags: :mod:`~hawt_bag.writer`,
:mod:`~hawt_bag.reader` (with :mod:`~hawt_bag.chunks`), :mod:`~hawt_bag.metadata`
(metadata.yaml v9, offered QoS), :mod:`~hawt_bag.definitions` (embedded message definitions),
:mod:`~hawt_bag.mcap` (record primitives), :mod:`~hawt_bag.cdr` and :mod:`~hawt_bag.errors`.
"""

from hawt_bag.definitions import message_definition
from hawt_bag.errors import BagError, BagWarning, CdrError
from hawt_bag.metadata import offered_qos_profiles, offered_qos_yaml
from hawt_bag.reader import BagReader
from hawt_bag.writer import BagWriter

__all__ = [
    "BagError",
    "BagReader",
    "BagWarning",
    "BagWriter",
    "CdrError",
    "message_definition",
    "offered_qos_profiles",
    "offered_qos_yaml",
]
