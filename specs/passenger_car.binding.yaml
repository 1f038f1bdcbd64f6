# Topic binding of the passenger car's ROS 2 stack for specs/passenger_car.rv; rvmon finds it
# beside the spec. See docs/ros2.md.
vehicle frame: base_link          # ISO 8855, origin at the rear-axle centre on the road
reorder window: 100 ms            # the lidar's lists arrive 80 ms after sensing, the camera's 30 ms
domain: 0
topics:
  /perception/camera/front/detections:
    source: camera                # 2.5D boxes of camera front (the spec's intrinsics and mounting)
    type: vision_msgs/msg/Detection2DArray
    depth: results.pose.pose.position.z   # the best hypothesis's position z: metres along the optical axis
  /sensing/camera/front/camera_info:
    source: camera                # checked against the spec's camera front: k within 0.5 px, image size exact
    type: sensor_msgs/msg/CameraInfo
  /perception/lidar/objects:
    source: lidar
    type: autoware_perception_msgs/msg/DetectedObjects
  /localization/kinematic_state:
    source: ego
    type: nav_msgs/msg/Odometry   # speed twist.twist.linear.x, yaw rate twist.twist.angular.z
  /vehicle/status/steering_status:
    source: ego
    type: autoware_vehicle_msgs/msg/SteeringReport
