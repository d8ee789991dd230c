"""ROS bags to measured logs: ROS 1 ``.bag``, ROS 2 ``.db3`` and ``.mcap`` (a file or a bag folder).

Read through ``rosbags`` (pure Python, no ROS installation). The user names the topics; each
stream's samples are taken at their header stamps (or their receive times) and the log's rows
are the union of the streams' stamps over the span where every stream has begun and none has
ended, each stream held between its own samples (zero-order hold), as ``docs/log-format.md``
allows. Time in the log is relative to its first row; the YAML's ``import`` block records the
absolute origin, the stamps used, the topics and the frames.

Conventions of the bag → the log's:

- the wrench: ``geometry_msgs/WrenchStamped`` in its ``header.frame_id``; that frame must be the
  sensor frame unless a fixed transform (the wrench frame in the sensor frame) is given; the
  sign is a required choice (:class:`WrenchSign`), the log's is the force on the object;
- joints: ``sensor_msgs/JointState`` mapped to the robot model's joints by name;
- pose: ``geometry_msgs/PoseStamped`` of the sensor frame, or the chain PARENT → CHILD of
  ``/tf`` and ``/tf_static`` (one moving transform at most, the rest static);
- IMU: ``sensor_msgs/Imu`` (REP 145: the accelerometer reads a − g), rotated from its frame to
  the sensor frame by a fixed transform given or found in ``/tf_static``.

Every bad input raises one :class:`~oed.errors.LogError` naming the bag and the topic.
"""


from oed.identify.bags.assemble import import_bag
from oed.identify.bags.reading import format_topics, list_topics
from oed.identify.bags.settings import BagImport, Stamps, TopicSummary, Transform, WrenchSign

__all__ = ["BagImport", "Stamps", "TopicSummary", "Transform", "WrenchSign", "format_topics", "import_bag",
           "list_topics"]
