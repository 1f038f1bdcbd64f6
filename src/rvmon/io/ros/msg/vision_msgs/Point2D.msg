# vision_msgs 4.x: a point in pixels.
float64 x
float64 y
