# vision_msgs 4.x: a position in pixels and an orientation in radians.
vision_msgs/Point2D position
float64 theta
