# INS solution minus the estimated errors.
std_msgs/Header header
string mode                 # ins_only | gnss | diss | gnss_diss | autonomous
float64 latitude            # rad
float64 longitude           # rad
float64 altitude            # m
geometry_msgs/Vector3 velocity         # ENU, m/s
float64 roll                # rad
float64 pitch               # rad
float64 yaw                 # rad, from east, counter-clockwise
float64[4] velocity_covariance         # east/north block, row-major, (m/s)^2
