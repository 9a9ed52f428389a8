# INS solution of the gyro-stabilised platform (REP-103: ENU local level, yaw from east CCW).
std_msgs/Header header
float64 latitude            # rad
float64 longitude           # rad
float64 altitude            # m
geometry_msgs/Vector3 velocity         # ENU ground velocity, m/s
geometry_msgs/Vector3 specific_force   # ENU specific force, m/s^2
float64 roll                # rad
float64 pitch               # rad
float64 yaw                 # rad, from east, counter-clockwise
geometry_msgs/Vector3 platform_rate    # angular rate of the platform (E, N, U), rad/s
