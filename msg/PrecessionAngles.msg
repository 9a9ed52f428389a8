# Precession angles of the platform's three two-degree-of-freedom gyros (monograph 2.2).
# Field names avoid Python keywords (lambda): rosidl's Python generator would emit invalid code.
std_msgs/Header header
float64 delta               # rad, gyro 1
float64 lambda_angle        # rad, gyro 2 (the monograph's λ)
float64 theta               # rad, gyro 3 (the monograph's ϑ)
