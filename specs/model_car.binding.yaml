# Topic binding of the model car's ROS 2 stack for specs/model_car.rv (and model_car_modes.rv
# through --binding). rvmon finds it beside the spec; see docs/ros2.md.
vehicle frame: base_link          # ISO 8855, origin at the rear-axle centre
reorder window: 50 ms             # restore stamp order over this much delivery jitter
domain: 0                         # ROS_DOMAIN_ID, for rvmon live
topics:
  /perception/camera/detections:
    source: camera
    type: vision_msgs/msg/Detection3DArray
  /perception/lidar/objects:
    source: lidar                 # autoware_perception_msgs/msg/DetectedObjects (or vision_msgs)
  /localization/kinematic_state:
    source: ego
    type: nav_msgs/msg/Odometry   # speed: twist.twist.linear.x
  /vehicle/status/steering_status:
    source: ego
    type: autoware_vehicle_msgs/msg/SteeringReport
transforms:
  camera_link: {x: 0.25 m, y: 0 m, yaw: 0 deg}   # the camera sits 0.25 m ahead of the rear axle
